-- wrk script of scripts/load.sh's burst: POST /api/v1/jobs, each thread stopping after
-- PER_THREAD answers (from the environment); answers other than 202 go to stderr.
wrk.method = "POST"
wrk.headers["Content-Type"] = "application/json"
wrk.body = '{"preset":"fig4a","overrides":{"solver":{"iterations":1}}}'
local per_thread = tonumber(os.getenv("PER_THREAD"))
local done = 0
response = function(status, headers, body)
  done = done + 1
  if status ~= 202 then io.stderr:write("status " .. status .. "\n") end
  if done >= per_thread then wrk.thread:stop() end
end
