local now = redis.call('TIME')
local now_ms = tonumber(now[1]) * 1000 + math.floor(tonumber(now[2]) / 1000)
if tonumber(ARGV[12]) > 0 and now_ms > tonumber(ARGV[12]) then return {5, '', ''} end
if ARGV[7] == '1' then
  local prev = redis.call('GET', KEYS[3])
  if prev then
    local sep = string.find(prev, ' ', 1, true)
    if not sep then return {2, prev, ''} end
    if string.sub(prev, sep + 1) ~= ARGV[11] then return {4, '', ''} end
    return {2, string.sub(prev, 1, sep - 1), ''}
  end
end
local len = redis.call('XLEN', KEYS[1])
local pending = 0
local ok, info = pcall(redis.call, 'XPENDING', KEYS[1], ARGV[1])
if ok and type(info) == 'table' then pending = tonumber(info[1]) or 0 end
if len - pending >= tonumber(ARGV[2]) then return {0, '', ''} end
if tonumber(ARGV[13]) > 0 then
  local n = 0
  for _, j in ipairs(redis.call('SMEMBERS', KEYS[5])) do
    local st = redis.call('HGET', ARGV[14] .. ':job:' .. j, 'status')
    if st == 'queued' or st == 'running' then n = n + 1 else redis.call('SREM', KEYS[5], j) end
  end
  if n >= tonumber(ARGV[13]) then return {6, '', ''} end
end
redis.call('HSET', KEYS[2], 'kind', ARGV[4], 'request', ARGV[5], 'status', 'queued', 'attempts', 0, 'tenant', ARGV[10])
if ARGV[7] == '1' then redis.call('HSET', KEYS[2], 'idem', KEYS[3]) end
redis.call('EXPIRE', KEYS[2], tonumber(ARGV[6]))
local e = redis.call('XADD', KEYS[1], '*', 'id', ARGV[3])
if ARGV[7] == '1' then redis.call('SET', KEYS[3], ARGV[3] .. ' ' .. ARGV[11], 'EX', tonumber(ARGV[8])) end
local pos = redis.call('INCR', KEYS[6])
redis.call('ZADD', KEYS[4], pos, ARGV[3])
redis.call('ZREMRANGEBYRANK', KEYS[4], 0, -10001)
redis.call('EXPIRE', KEYS[4], tonumber(ARGV[6]))
redis.call('SADD', KEYS[5], ARGV[3])
redis.call('EXPIRE', KEYS[5], tonumber(ARGV[6]))
local ring = ARGV[14] .. ':ring'
local tq = ARGV[14] .. ':tenant:' .. ARGV[10] .. ':queue'
if ARGV[9] ~= '' and ok and len - pending == 0 and redis.call('LLEN', ring) == 0 then
  -- No job waits (none queued, every entry delivered), so the one entry a read delivers is
  -- this one, and it is bound to this job at once.
  local rok, r = pcall(redis.call, 'XREADGROUP', 'GROUP', ARGV[1], ARGV[9], 'COUNT', 1, 'STREAMS', KEYS[1], '>')
  if rok and type(r) == 'table' and r[1] and r[1][2][1] and r[1][2][1][1] == e then
    redis.call('HSET', KEYS[2], 'status', 'running', 'attempts', 1, 'entry', e)
    redis.call('HSET', ARGV[14] .. ':bound', e, ARGV[3])
    local run = ARGV[14] .. ':tenant:' .. ARGV[10] .. ':running'
    redis.call('SADD', run, ARGV[3])
    redis.call('EXPIRE', run, tonumber(ARGV[6]))
    return {3, ARGV[3], e}
  end
end
-- The tenant's own queue; a tenant that had none waiting joins the ring of turns.
if redis.call('RPUSH', tq, ARGV[3]) == 1 then
  redis.call('LREM', ring, 0, ARGV[10])
  redis.call('RPUSH', ring, ARGV[10])
end
return {1, ARGV[3], ''}
