
if ARGV[7] == '1' then
  local prev = redis.call('GET', KEYS[3])
  if prev then return {2, prev, ''} end
end
local len = redis.call('XLEN', KEYS[1])
local pending = 0
local ok, info = pcall(redis.call, 'XPENDING', KEYS[1], ARGV[1])
if ok and type(info) == 'table' then pending = tonumber(info[1]) or 0 end
if len - pending >= tonumber(ARGV[2]) then return {0, '', ''} end
redis.call('HSET', KEYS[2], 'kind', ARGV[4], 'request', ARGV[5], 'status', 'queued', 'attempts', 0)
redis.call('EXPIRE', KEYS[2], tonumber(ARGV[6]))
local e = redis.call('XADD', KEYS[1], '*', 'id', ARGV[3])
if ARGV[7] == '1' then redis.call('SET', KEYS[3], ARGV[3], 'EX', tonumber(ARGV[8])) end
if ARGV[9] ~= '' and ok and len - pending == 0 then
  -- Nothing else waits, so the one entry a read delivers is this one.
  local rok, r = pcall(redis.call, 'XREADGROUP', 'GROUP', ARGV[1], ARGV[9], 'COUNT', 1, 'STREAMS', KEYS[1], '>')
  if rok and type(r) == 'table' and r[1] and r[1][2][1] and r[1][2][1][1] == e then
    redis.call('HSET', KEYS[2], 'status', 'running', 'attempts', 1)
    return {3, ARGV[3], e}
  end
end
return {1, ARGV[3], ''}
