-- wrk script: POST a new version (distinct content every request) with a bearer token.
local token = os.getenv("GC_BENCH_TOKEN")
local seed = tonumber(os.getenv("GC_BENCH_SEED") or "0")
local vsg = os.getenv("GC_BENCH_VSG")  -- a grasp.vsg.VSGParameters JSON document
local think_ms = tonumber(os.getenv("GC_BENCH_THINK_MS") or "0")  -- pause after each response (paced runs)
wrk.method = "POST"
wrk.headers["Authorization"] = "Bearer " .. token
wrk.headers["Content-Type"] = "application/json"

local thread_counter = 0
setup = function(thread)
  thread_counter = thread_counter + 1
  thread:set("thread_id", thread_counter)
end

local n = 0
init = function(args)
  math.randomseed(seed * 1000 + (thread_id or 0))
end

request = function()
  n = n + 1
  local body = string.format(
    '{"payload":{"grasp_type":"tripod","fingers":[0,1,2],"volar":false,"hand_model":"armar3b_hand",' ..
    '"vsg":%s,"dmp":{"weights":[%.6f,%.6f,%.6f],"run":"%d-%d-%d"}},"producer":"bench"}',
    vsg, math.random(), math.random(), math.random(), seed, thread_id or 0, n)
  return wrk.format(nil, nil, nil, body)
end

delay = function()
  return think_ms
end

done = function(summary, latency, requests)
  io.write(string.format('GC_BENCH {"requests":%d,"duration_us":%d,"non_2xx":%d,"socket_errors":%d,"p50_us":%d,"p99_us":%d}\n',
    summary.requests, summary.duration, summary.errors.status,
    summary.errors.connect + summary.errors.read + summary.errors.write + summary.errors.timeout,
    latency:percentile(50), latency:percentile(99)))
end
