// The API's controllers: each parses the request, calls the service or the
// core, and serialises the answer. Errors are thrown, never written here.
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <set>
#include <string>

#include "heavy_reads.hpp"
#include "http_server.hpp"
#include "jobs.hpp"
#include "metrics.hpp"
#include "otoc/server/config.hpp"
#include "router.hpp"
#include "sweeps.hpp"

namespace otoc::server {

// Simulations run on the HTTP thread, so their size is capped.
inline constexpr long kMaxSimulationIntervals = 100'000;

class Api {
 public:
  // `heavy`: the node's memory account, which its solves hold too.
  Api(JobService& jobs, SweepService& sweeps, Engine& engine, Metrics& metrics,
      const Config& config, HeavyReads& heavy);
  void register_routes(Router& router);
  // SIGTERM: new event streams get 503, health says "stopping".
  void set_stopping() { stopping_ = true; }

 private:
  void submit_job(RequestContext&);
  void list_jobs(RequestContext&);
  void get_job(RequestContext&);
  void get_result(RequestContext&);
  void get_spec(RequestContext&);
  void job_events(RequestContext&);
  void patch_job(RequestContext&);  // name, notes, tags
  void delete_job(RequestContext&);
  // sweep_controllers.cpp
  void submit_sweep(RequestContext&);
  void list_sweeps(RequestContext&);
  void get_sweep(RequestContext&);
  void delete_sweep(RequestContext&);
  void sweep_points(RequestContext&);
  void sweep_point(RequestContext&);
  void sweep_point_result(RequestContext&);
  void sweep_events(RequestContext&);
  void simulate(RequestContext&);
  void regime(RequestContext&);
  void list_presets(RequestContext&);
  void get_preset(RequestContext&);
  void defaults(RequestContext&);
  void health(RequestContext&);
  void metrics(RequestContext&);
  void nodes(RequestContext&);       // GET /nodes: the live nodes
  nlohmann::json node_json() const;  // this node, for /health
  void openapi(RequestContext&);

  JobService& jobs_;
  SweepService& sweeps_;
  Engine& engine_;
  Metrics& metrics_;
  const Config& config_;
  std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now();
  std::atomic<bool> stopping_{false};
  AddressSlots streams_;  // open event streams, per client address
  HeavyReads& heavy_;     // reads that recompute or build much
  // A heavy read's stop hook: the client gone (cancel), --job-timeout from now.
  std::function<StopRequest()> read_stop() const;
  // An event stream's slot (released when the stream ends); throws 503
  // beyond the caps or while stopping. Job and sweep streams share them.
  std::shared_ptr<void> stream_slot(const httplib::Request&);
  std::chrono::milliseconds keepalive() const;  // --sse-keepalive
};

// Request and response helpers the controllers share (controllers.cpp).
void require_json(const httplib::Request&);
nlohmann::json parse_body(const httplib::Request&);  // depth-limited
void send_json(httplib::Response&, const nlohmann::json& body, int status = 200);
std::vector<std::string> split_list(const std::string&);  // "a,b" -> {a, b}
// ?status=a,b as statuses (400 naming the allowed ones), ?limit= (1..1000,
// default 50), and the Idempotency-Key header (at most 255 characters), as
// every list and submit route takes them.
std::set<JobStatus> status_filter(const httplib::Request&);
std::size_t list_limit(const httplib::Request&);
std::string idempotency_key(const httplib::Request&);

// The OpenAPI 3.1 description of the routes above (openapi.cpp).
const std::string& openapi_document();

}  // namespace otoc::server
