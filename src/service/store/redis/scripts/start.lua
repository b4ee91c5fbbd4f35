
local f = redis.call('HMGET', KEYS[1], 'kind', 'request')
if not f[1] or not f[2] or redis.call('EXISTS', KEYS[2]) == 1 then return {0, '', '', 0, 0} end
local a = redis.call('HINCRBY', KEYS[1], 'attempts', 1)
local c = redis.call('EXISTS', KEYS[3])
if a <= tonumber(ARGV[2]) and c == 0 then
  redis.call('HSET', KEYS[1], 'status', 'running')
  redis.call('PUBLISH', ARGV[4], 'u:' .. ARGV[1])
end
local req = ''
if ARGV[3] == '1' then req = f[2] end
return {1, f[1], req, a, c}
