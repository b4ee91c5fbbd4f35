local t = redis.call('HGET', KEYS[1], 'tenant') or ''
local p = ARGV[6]
redis.call('XADD', KEYS[2], '*', 'id', ARGV[2])
redis.call('HINCRBY', KEYS[1], 'attempts', tonumber(ARGV[3]))
redis.call('HSET', KEYS[1], 'status', 'queued')
redis.call('XACK', KEYS[2], ARGV[4], ARGV[1])
redis.call('XDEL', KEYS[2], ARGV[1])
redis.call('HDEL', KEYS[3], ARGV[1])
redis.call('SREM', p .. ':tenant:' .. t .. ':running', ARGV[2])
-- First in its tenant's queue again; the tenant rejoins the ring if it had left it.
if redis.call('LPUSH', p .. ':tenant:' .. t .. ':queue', ARGV[2]) == 1 then
  redis.call('LREM', KEYS[4], 0, t)
  redis.call('LPUSH', KEYS[4], t)
end
redis.call('PUBLISH', ARGV[5], 'u:' .. ARGV[2])
return 1
