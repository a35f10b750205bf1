#include "pg_queue.hpp"

#include <nlohmann/json.hpp>

namespace otoc::server::pg {

// The statements every job runs are prepared: parsed and planned once per
// connection, not once per job. prepare() only notes the definition (the
// same again is a no-op); libpqxx registers it with the server at its first
// use on a connection, so a new connection after a restart prepares anew.
std::optional<Claim> claim(pqxx::connection_base& c, const std::string& node, double lease_s,
                           std::int64_t now_ms, double max_work) {
  c.prepare("otoc_claim", std::string("WITH claimed AS (") +
                              " UPDATE jobs SET status = 'running', lease_owner = $1,"
                              " lease_until = clock_timestamp() + make_interval(secs => $2),"
                              " lease_token = nextval('job_lease_tokens'), attempts = attempts + 1,"
                              " started_ms = $3"
                              " WHERE id = (SELECT id FROM jobs WHERE status = 'queued'"
                              "             AND ($4::float8 <= 0 OR work <= $4::float8)"
                              "             ORDER BY id LIMIT 1 FOR UPDATE SKIP LOCKED)"
                              " RETURNING lease_token, cancel_requested, " +
                              kJobColumns +
                              "),"
                              " run AS (INSERT INTO job_runs (job_id, node, lease_token, attempt)"
                              "         SELECT id, $1, lease_token, attempts FROM claimed)"
                              " SELECT * FROM claimed");
  pqxx::work tx(c);
  auto rows = tx.exec_prepared("otoc_claim", node, lease_s, now_ms, max_work);
  tx.commit();
  if (rows.empty()) return std::nullopt;
  Claim out;
  out.token = rows[0][0].as<std::int64_t>();
  out.cancel_requested = rows[0][1].as<bool>();
  out.record = job_from_row(Columns{rows[0]}, 2);
  out.id = out.record.id;
  out.attempts = out.record.attempts;
  return out;
}

std::string token_array(const std::vector<std::int64_t>& tokens) {
  std::string list = "{";
  for (auto t : tokens) list += (list.size() > 1 ? "," : "") + std::to_string(t);
  return list + "}";
}

std::vector<Held> renew_leases(pqxx::transaction_base& tx, const std::string& node, double lease_s,
                               const std::vector<std::int64_t>& tokens) {
  auto rows = tx.exec_params(
      "UPDATE jobs SET lease_until = clock_timestamp() + make_interval(secs => $2)"
      " WHERE status = 'running' AND lease_owner = $1 AND lease_token = ANY($3::bigint[])"
      " RETURNING id, lease_token, cancel_requested",
      node, lease_s, token_array(tokens));
  std::vector<Held> out;
  for (const auto& row : rows)
    out.push_back({row[0].as<std::string>(), row[1].as<std::int64_t>(), row[2].as<bool>()});
  return out;
}

bool finish_fenced(pqxx::connection_base& c, const JobRecord& r, std::int64_t token,
                   const std::string& result_json) {
  return finish_fenced(c, r, token, StoredResult{result_json, "", {}});
}

bool finish_fenced(pqxx::connection_base& c, const JobRecord& r, std::int64_t token,
                   const StoredResult& stored) {
  const std::string summary = r.summary ? dump(to_json(*r.summary)) : "";
  const std::string error = r.error ? dump(to_json(*r.error)) : "";
  // The control as a binary bytea parameter (doubles, native byte order, as
  // the store keeps it), NULL without a compact result.
  c.prepare("otoc_finish",
            "UPDATE jobs SET status = $1, finished_ms = NULLIF($2::bigint, 0),"
            " summary = NULLIF($3, ''), error = NULLIF($4, ''), restarts = $5,"
            " result = NULLIF($6, ''), solution = NULLIF($9, ''),"
            " control = CASE WHEN $11 THEN $10::bytea END,"
            " lease_owner = NULL, lease_until = NULL"
            " WHERE id = $7 AND status = 'running' AND lease_token = $8");
  c.prepare(
      "otoc_run_end",
      "UPDATE job_runs SET ended_at = clock_timestamp(), outcome = $2 WHERE lease_token = $1");
  const pqxx::binarystring control(stored.u.data(), stored.u.size() * sizeof(double));
  pqxx::work tx(c);
  auto res = tx.exec_prepared("otoc_finish", std::string(name(r.status)), r.finished_ms, summary,
                              error, r.restarts, stored.legacy, r.id, token, stored.doc, control,
                              !stored.doc.empty());
  if (res.affected_rows() != 1) return false;  // nothing written; the transaction rolls back
  tx.exec_prepared("otoc_run_end", token, std::string(name(r.status)));
  tx.commit();
  return true;
}

bool requeue_fenced(pqxx::connection_base& c, const std::string& id, std::int64_t token) {
  pqxx::work tx(c);
  auto res = tx.exec_params(
      "UPDATE jobs SET status = 'queued', started_ms = NULL, lease_owner = NULL,"
      " lease_until = NULL WHERE id = $1 AND status = 'running' AND lease_token = $2",
      id, token);
  if (res.affected_rows() != 1) return false;
  tx.exec_params(
      "UPDATE job_runs SET ended_at = clock_timestamp(), outcome = 'interrupted'"
      " WHERE lease_token = $1",
      token);
  tx.exec(std::string("NOTIFY ") + kWorkChannel);
  tx.commit();
  return true;
}

// A lease that ran out while PostgreSQL was down says nothing of its node,
// which could not renew it. The grace counts from the first node back (the
// oldest client session: a loaded postmaster may take seconds to accept
// connections after it starts), not from the start. An owner heard since
// the start renewed all it holds in that heartbeat: its expired lease is
// not waited for, nor is any lease where no restart came between.
std::string rescuable(const std::string& table, int grace_param) {
  const std::string heard_since_start =
      "EXISTS (SELECT 1 FROM nodes n WHERE n.id = " + table +
      ".lease_owner AND n.heartbeat_at >= pg_postmaster_start_time())";
  const std::string first_back =
      "greatest(pg_postmaster_start_time(), (SELECT min(backend_start) FROM pg_stat_activity"
      " WHERE backend_type = 'client backend' AND datname = current_database()))";
  return table + ".lease_until < clock_timestamp() AND (" + heard_since_start +
         " OR clock_timestamp() >= " + first_back + " + make_interval(secs => $" +
         std::to_string(grace_param) + "::float8))";
}

Rescued rescue(pqxx::connection_base& c, int max_attempts, const std::string& lost_error,
               std::int64_t now_ms, double restart_grace_s) {
  Rescued out;
  pqxx::work tx(c);
  // Released with the transaction.
  if (!tx.exec_params1("SELECT pg_try_advisory_xact_lock($1)", kHousekeepingLock)[0].as<bool>())
    return out;
  out.ran = true;
  // One statement, so one snapshot: the jobs whose lease has expired fail
  // (out of attempts) or go back to the queue, and exactly their runs end,
  // fenced from their nodes' writes from then on. (As three statements, a
  // lease that expired between the first and the last left its job queued
  // again with its run still open: seen under load in the kill -9 test.)
  const std::string expired = " WHERE status = 'running' AND " + rescuable("jobs", 4);
  const std::string sql =
      "WITH failed AS ("
      "  UPDATE jobs SET status = 'failed', finished_ms = $2, error = $3,"
      "  lease_owner = NULL, lease_until = NULL" +
      expired +
      " AND attempts >= $1 RETURNING id, lease_token),"
      " requeued AS ("
      "  UPDATE jobs SET status = 'queued', started_ms = NULL, lease_owner = NULL,"
      "  lease_until = NULL" +
      expired +
      " AND attempts < $1 RETURNING id, lease_token),"
      " ended AS ("
      "  UPDATE job_runs SET ended_at = clock_timestamp(), outcome = 'expired'"
      "  WHERE lease_token IN (SELECT lease_token FROM failed"
      "                        UNION ALL SELECT lease_token FROM requeued))"
      " SELECT id, true FROM failed UNION ALL SELECT id, false FROM requeued";
  for (const auto& row : tx.exec_params(sql, max_attempts, now_ms, lost_error, restart_grace_s))
    (row[1].as<bool>() ? out.failed : out.requeued).push_back(row[0].as<std::string>());
  if (!out.requeued.empty()) tx.exec(std::string("NOTIFY ") + kWorkChannel);
  tx.commit();
  return out;
}

}  // namespace otoc::server::pg
