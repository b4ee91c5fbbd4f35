local bound = redis.call('HGET', KEYS[1], ARGV[1])
local p = ARGV[2]
if bound then
  local t = redis.call('HGET', p .. ':job:' .. bound, 'tenant') or ''
  return {bound, 0, t, redis.call('SCARD', p .. ':tenant:' .. t .. ':running')}
end
local ring = p .. ':ring'
-- The tenants the worker's slot passes over (the reserve), ARGV[7] onwards.
local skip = {}
for i = 7, #ARGV do skip[ARGV[i]] = true end
for _ = 1, 64 do
  local tenants = redis.call('LRANGE', ring, 0, tonumber(ARGV[4]) - 1)
  if #tenants == 0 then break end
  -- The tenant with the fewest running jobs, the earliest in the ring among equals.
  local best, fewest = nil, nil
  for _, t in ipairs(tenants) do
    if not skip[t] then
      local n = redis.call('SCARD', p .. ':tenant:' .. t .. ':running')
      if fewest == nil or n < fewest then best, fewest = t, n end
    end
  end
  if best == nil then
    -- Only passed-over tenants wait: the entry stays this consumer's, unbound, its idle time
    -- reset so that no lease expires on it while the worker looks again.
    redis.call('XCLAIM', KEYS[2], ARGV[5], ARGV[6], 0, ARGV[1], 'JUSTID')
    return {'', 2, '', 0}
  end
  local q = p .. ':tenant:' .. best .. ':queue'
  local job = redis.call('LPOP', q)
  redis.call('LREM', ring, 0, best)
  if redis.call('LLEN', q) > 0 then redis.call('RPUSH', ring, best) end
  if job then
    redis.call('HSET', KEYS[1], ARGV[1], job)
    local st = redis.call('HGET', p .. ':job:' .. job, 'status')
    if st == 'queued' or st == 'running' then
      redis.call('HSET', p .. ':job:' .. job, 'entry', ARGV[1])
      local run = p .. ':tenant:' .. best .. ':running'
      redis.call('SADD', run, job)
      redis.call('EXPIRE', run, tonumber(ARGV[3]))
    end
    return {job, 1, best, redis.call('SCARD', p .. ':tenant:' .. best .. ':running')}
  end
end
-- No tenant has a job queued: the entry's own job, if no entry was ever bound to it and it is
-- not final (an entry queued before the tenants' queues existed).
local e = redis.call('XRANGE', KEYS[2], ARGV[1], ARGV[1])
if e[1] then
  local f = e[1][2]
  for i = 1, #f, 2 do
    local job = p .. ':job:' .. f[i + 1]
    local st = f[i] == 'id' and redis.call('HGET', job, 'status')
    if (st == 'queued' or st == 'running') and redis.call('HEXISTS', job, 'entry') == 0 then
      redis.call('HSET', KEYS[1], ARGV[1], f[i + 1])
      redis.call('HSET', job, 'entry', ARGV[1])
      return {f[i + 1], 1, redis.call('HGET', job, 'tenant') or '', 1}
    end
  end
end
return {'', 0, '', 0}
