// The job queue in PostgreSQL, for nodes that share one database:
// claims with FOR UPDATE SKIP LOCKED, leases renewed by heartbeat, rescue of
// expired leases, and writes fenced by the lease's token: the primitives
// pg_engine.cpp runs. Each runs in one transaction on the connection given
// and throws what libpqxx throws.
// Every run of a job has a row in job_runs (its lease token, node, attempt,
// start and end), written in the transaction that starts or ends the run.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <pqxx/pqxx>

#include "engine.hpp"
#include "job.hpp"
#include "rows.hpp"
#include "stored_result.hpp"

namespace otoc::server::pg {

struct Claim {
  std::string id;
  std::int64_t token = 0;  // fences this run's writes
  int attempts = 0;        // with this one
  JobRecord record;        // the job as claimed (running, this attempt)
  bool cancel_requested = false;
};

// The oldest queued job, now running on `node` with a lease of `lease_s`
// seconds; none if nothing is queued or every queued row is being claimed.
// Concurrent claims never return one job twice. With `max_work` > 0 (the
// express lane) only a job whose stored work estimate is at most that.
// The job's record comes back in the claim's own transaction: a claim
// committed is a claim its caller knows of.
std::optional<Claim> claim(pqxx::connection_base&, const std::string& node, double lease_s,
                           std::int64_t now_ms, double max_work = 0);

// A lease a node still holds after a heartbeat.
struct Held {
  std::string id;
  std::int64_t token = 0;
  bool cancel_requested = false;
};

// Lease tokens as a PostgreSQL array literal, for `= ANY($n::bigint[])`.
std::string token_array(const std::vector<std::int64_t>& tokens);

// Renews the leases of the runs `node` has whose tokens are in `tokens`
// (its workers' runs; in the heartbeat's transaction): a lease of the
// node's that no worker here holds (a claim whose commit's outcome was
// unknown) runs out and is rescued, rather than renewed for ever. The
// leases renewed.
std::vector<Held> renew_leases(pqxx::transaction_base&, const std::string& node, double lease_s,
                               const std::vector<std::int64_t>& tokens);

// The job's end, written only if `token` still holds its lease: false means
// the lease was lost (rescued, perhaps claimed by another node) and nothing
// was written.
bool finish_fenced(pqxx::connection_base&, const JobRecord&, std::int64_t token,
                   const std::string& result_json);
// The same with the result in its stored form (compact or legacy).
bool finish_fenced(pqxx::connection_base&, const JobRecord&, std::int64_t token,
                   const StoredResult& result);
// Queued again (a shutdown interrupted the run), written only under `token`.
bool requeue_fenced(pqxx::connection_base&, const std::string& id, std::int64_t token);

struct Rescued {
  bool ran = false;  // false: another node holds the housekeeping lock
  std::vector<std::string> requeued, failed;
};

// Running jobs whose lease has expired: queued again, or failed with
// `lost_error` (a JobError's JSON) once they have had `max_attempts`. One
// node at a time (an advisory lock), so two rescuers never race. Their runs
// end (outcome `expired`); re-queued jobs NOTIFY kWorkChannel.
// After a restart of PostgreSQL, a lease whose node has not heartbeated
// since waits `restart_grace_s` from when the first node was back: while
// the database was down no node could renew, and a live node needs a
// moment after it reconnects. Without a restart nothing waits.
Rescued rescue(pqxx::connection_base&, int max_attempts, const std::string& lost_error,
               std::int64_t now_ms, double restart_grace_s = 0);

// SQL: `table`'s row (lease_until, lease_owner) has a lease to rescue, as
// rescue() says, with the grace in seconds the statement's parameter
// `grace_param` ($N).
std::string rescuable(const std::string& table, int grace_param);

// A row's columns as rows.hpp reads them (NULL as "" and 0).
struct Columns {
  const pqxx::row& row;
  std::string text(int i) const { return row[i].is_null() ? "" : row[i].as<std::string>(); }
  std::int64_t integer(int i) const { return row[i].is_null() ? 0 : row[i].as<std::int64_t>(); }
  double real(int i) const { return row[i].is_null() ? 0 : row[i].as<double>(); }
};

// A NOTIFY on kWorkChannel tells idle workers a job or a sweep's chunk may
// be queued; on kCancelChannel (payload: the job's or sweep's id) that a
// cancel was asked.
inline constexpr const char* kWorkChannel = "otoc_work";
inline constexpr const char* kCancelChannel = "otoc_cancel";

constexpr long long kHousekeepingLock = 0x6f746f63'0003;  // "otoc", 3

}  // namespace otoc::server::pg
