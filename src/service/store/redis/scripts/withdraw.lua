local h = redis.call('HMGET', KEYS[1], 'status', 'tenant', 'idem', 'entry')
local st, t, ik, e = h[1], h[2] or '', h[3], h[4]
if not st then return 0 end
-- Queued (claimed or not, not started), or delivered to the withdrawing replica's own direct
-- run: nobody else runs it, so it goes whole. Started elsewhere: cancelled.
local mine = false
if e and st == 'running' then
  local pe = redis.call('XPENDING', KEYS[2], ARGV[4], e, e, 1)
  mine = pe[1] ~= nil and pe[1][2] == ARGV[2]
end
if st ~= 'queued' and not mine then
  if st == 'running' then
    redis.call('SET', KEYS[5], '1', 'EX', tonumber(ARGV[6]))
    redis.call('PUBLISH', ARGV[5], 'c:' .. ARGV[1])
    return 2
  end
  return 3
end
local p = ARGV[3]
local tq = p .. ':tenant:' .. t .. ':queue'
redis.call('LREM', tq, 0, ARGV[1])
if redis.call('LLEN', tq) == 0 then redis.call('LREM', KEYS[4], 0, t) end
if e then
  redis.call('XACK', KEYS[2], ARGV[4], e)
  redis.call('XDEL', KEYS[2], e)
  redis.call('HDEL', KEYS[3], e)
end
redis.call('SREM', p .. ':tenant:' .. t .. ':running', ARGV[1])
redis.call('SREM', p .. ':tenant:' .. t .. ':active', ARGV[1])
redis.call('ZREM', p .. ':tenant:' .. t .. ':jobs', ARGV[1])
if ik then
  local v = redis.call('GET', ik)
  if v and string.sub(v, 1, #ARGV[1] + 1) == ARGV[1] .. ' ' then redis.call('DEL', ik) end
end
redis.call('DEL', KEYS[1])
redis.call('PUBLISH', ARGV[5], 'u:' .. ARGV[1])
return 1
