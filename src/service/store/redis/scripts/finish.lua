if ARGV[11] ~= '' then
  local a = redis.call('HGET', KEYS[5], 'attempts')
  if tonumber(a or '0') > tonumber(ARGV[11]) then return -1 end
end
local w = 0
if ARGV[1] == '' then
  if redis.call('EXISTS', KEYS[1]) == 0 then w = 1 end
elseif redis.call('SET', KEYS[1], ARGV[1], 'NX', 'EX', tonumber(ARGV[2])) then
  w = 1
end
if w == 1 then
  local n = tonumber(ARGV[10])
  redis.call('ZADD', KEYS[2], tonumber(ARGV[3]), ARGV[4])
  redis.call('HSET', KEYS[3], ARGV[4], n)
  redis.call('INCRBY', KEYS[4], n)
  redis.call('HSET', KEYS[5], 'status', ARGV[5])
  redis.call('HDEL', KEYS[5], 'request')
  redis.call('EXPIRE', KEYS[5], tonumber(ARGV[2]))
  local ik = redis.call('HGET', KEYS[5], 'idem')
  if ik then redis.call('EXPIRE', ik, tonumber(ARGV[2])) end
end
if ARGV[6] ~= '' then
  pcall(redis.call, 'XACK', KEYS[6], ARGV[7], ARGV[6])
  pcall(redis.call, 'XDEL', KEYS[6], ARGV[6])
  redis.call('HDEL', KEYS[7], ARGV[6])
end
if w == 1 or ARGV[6] ~= '' then
  local t = redis.call('HGET', KEYS[5], 'tenant')
  if t then redis.call('SREM', ARGV[12] .. ':tenant:' .. t .. ':running', ARGV[4]) end
end
if w == 1 and ARGV[9] == '1' then
  redis.call('PUBLISH', ARGV[8], 'r:' .. ARGV[4] .. ':' .. ARGV[1])
else
  redis.call('PUBLISH', ARGV[8], 'u:' .. ARGV[4])
end
return w
