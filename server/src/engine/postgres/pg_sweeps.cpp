#include "pg_sweeps.hpp"

#include "pg_queue.hpp"

namespace otoc::server::pg {

namespace {

std::int64_t i64(std::size_t n) { return static_cast<std::int64_t>(n); }

// The sweep's end, if its last chunk has settled (none queued or running):
// succeeded when a point succeeded, failed when none did, cancelled as it
// was. Under the sweep's row lock, so that exactly one transaction ends it.
std::optional<JobStatus> end_if_settled(pqxx::transaction_base& tx, const std::string& id,
                                        std::int64_t now_ms) {
  auto rows = tx.exec_params(
      "UPDATE sweeps SET finished_ms = $2, status = CASE WHEN status = 'cancelled' THEN status"
      " WHEN (SELECT coalesce(sum(succeeded), 0) FROM sweep_chunks WHERE sweep_id = $1) > 0"
      " THEN 'succeeded' ELSE 'failed' END"
      " WHERE id = $1 AND finished_ms IS NULL AND NOT EXISTS (SELECT 1 FROM sweep_chunks"
      " WHERE sweep_id = $1 AND state IN ('queued', 'running')) RETURNING status",
      id, now_ms);
  if (rows.empty()) return std::nullopt;
  return status_column(id, rows[0][0].as<std::string>());
}

}  // namespace

void insert_sweep(pqxx::connection_base& c, const SweepRecord& r, std::size_t chunk_points) {
  pqxx::work tx(c);
  tx.exec_params(
      "INSERT INTO sweeps (id, status, request, document, idempotency_key, created_ms, points)"
      " VALUES ($1, $2, $3, $4, NULLIF($5, ''), $6, $7)",
      r.id, std::string(name(r.status)), r.request, r.document, r.idempotency_key, r.created_ms,
      i64(r.points));
  tx.exec_params(
      "INSERT INTO sweep_chunks (sweep_id, lo, hi)"
      " SELECT $1, g, least(g + $2, $3) FROM generate_series(0, $3 - 1, $2) g",
      r.id, i64(chunk_points), i64(r.points));
  tx.exec(std::string("NOTIFY ") + kWorkChannel);
  tx.commit();
}

std::vector<EngineSweep> select_sweeps(pqxx::transaction_base& tx, const std::string& where,
                                       const std::string& tail) {
  auto rows = tx.exec(
      std::string("SELECT ") + kSweepColumns +
      ", coalesce(c.succeeded, 0), coalesce(c.failed, 0), coalesce(c.running, 0) FROM sweeps s"
      " LEFT JOIN LATERAL (SELECT sum(succeeded) AS succeeded, sum(failed) AS failed,"
      " count(*) FILTER (WHERE state = 'running') AS running FROM sweep_chunks"
      " WHERE sweep_id = s.id) c ON true " +
      where + tail);
  std::vector<EngineSweep> out;
  out.reserve(rows.size());
  for (const auto& row : rows) {
    EngineSweep s;
    s.record = sweep_from_row(Columns{row});
    s.succeeded = row[kSweepColumnCount].as<std::size_t>();
    s.failed = row[kSweepColumnCount + 1].as<std::size_t>();
    s.running = row[kSweepColumnCount + 2].as<std::size_t>();
    out.push_back(std::move(s));
  }
  return out;
}

std::optional<SweepChunk> claim_chunk(pqxx::connection_base& c, const std::string& node,
                                      double lease_s, std::int64_t now_ms) {
  pqxx::work tx(c);
  auto rows = tx.exec_params(
      "UPDATE sweep_chunks SET state = 'running', lease_owner = $1,"
      " lease_until = clock_timestamp() + make_interval(secs => $2),"
      " lease_token = nextval('job_lease_tokens'), attempts = attempts + 1"
      " WHERE (sweep_id, lo) = (SELECT sweep_id, lo FROM sweep_chunks WHERE state = 'queued'"
      "                         ORDER BY sweep_id, lo LIMIT 1 FOR UPDATE SKIP LOCKED)"
      " RETURNING sweep_id, lo, hi, lease_token, attempts",
      node, lease_s);
  if (rows.empty()) return std::nullopt;
  SweepChunk k;
  k.sweep_id = rows[0][0].as<std::string>();
  k.lo = rows[0][1].as<std::size_t>();
  k.hi = rows[0][2].as<std::size_t>();
  k.token = rows[0][3].as<std::int64_t>();
  k.attempts = rows[0][4].as<int>();
  tx.exec_params(
      "UPDATE sweeps SET status = 'running', started_ms = $2 WHERE id = $1 AND status = 'queued'",
      k.sweep_id, now_ms);
  auto status = tx.exec_params("SELECT status FROM sweeps WHERE id = $1", k.sweep_id);
  k.cancel_requested = !status.empty() && status[0][0].as<std::string>() == "cancelled";
  // A chunk run again (rescued from a node that died) skips what is stored.
  std::set<std::size_t> stored;
  for (const auto& row :
       tx.exec_params("SELECT idx FROM sweep_points WHERE sweep_id = $1 AND idx >= $2 AND idx < $3",
                      k.sweep_id, i64(k.lo), i64(k.hi)))
    stored.insert(row[0].as<std::size_t>());
  for (std::size_t i = k.lo; i < k.hi; ++i)
    if (!stored.count(i)) k.todo.push_back(i);
  tx.commit();
  return k;
}

ChunkWrite write_chunk(pqxx::connection_base& c, const std::string& node, const SweepChunk& k,
                       const std::vector<ChunkPoint>& points, ChunkEnd end, std::int64_t now_ms) {
  ChunkWrite out;
  pqxx::work tx(c);
  auto sweep = tx.exec_params(std::string("SELECT status FROM sweeps WHERE id = $1") +
                                  (end == ChunkEnd::none ? "" : " FOR UPDATE"),
                              k.sweep_id);
  if (sweep.empty()) return out;  // deleted
  out.cancel_requested = sweep[0][0].as<std::string>() == "cancelled";
  // The fence, locked: no rescue commits between this check and the commit.
  auto fence = tx.exec_params(
      "SELECT succeeded + failed FROM sweep_chunks WHERE sweep_id = $1 AND lo = $2"
      " AND lease_token = $3 AND state = 'running' FOR UPDATE",
      k.sweep_id, i64(k.lo), k.token);
  if (fence.empty()) return out;
  out.held = true;
  std::int64_t ok = 0, bad = 0;
  if (!points.empty()) {
    std::string sql = "INSERT INTO sweep_points (sweep_id, idx, status, row, result, node) VALUES ";
    for (std::size_t i = 0; i < points.size(); ++i) {
      const auto& p = points[i];
      sql += (i ? ", (" : "(") + tx.quote(k.sweep_id) + ", " + std::to_string(p.point.index) +
             ", " + tx.quote(std::string(name(p.point.status))) + ", " + tx.quote(p.point.row) +
             ", " + (p.result.empty() ? std::string("NULL") : tx.quote(p.result)) + ", " +
             tx.quote(node) + ")";
    }
    // Stored already (a write retried after a lost answer): kept, not counted twice.
    sql += " ON CONFLICT (sweep_id, idx) DO NOTHING RETURNING status";
    for (const auto& row : tx.exec(sql)) ++(row[0].as<std::string>() == "succeeded" ? ok : bad);
  }
  std::string state = "running";
  if (end != ChunkEnd::none) {
    const bool complete = fence[0][0].as<std::int64_t>() + ok + bad >= i64(k.hi - k.lo);
    state = complete               ? "done"
            : out.cancel_requested ? "cancelled"
                                   : "queued";  // released: the rest for any node
  }
  // A release is not an attempt (a node shutting down hands its chunk back).
  tx.exec_params(
      "UPDATE sweep_chunks SET succeeded = succeeded + $3, failed = failed + $4, state = $5,"
      " attempts = attempts - CASE WHEN $5 = 'queued' THEN 1 ELSE 0 END,"
      " lease_owner = CASE WHEN $5 = 'running' THEN lease_owner END,"
      " lease_until = CASE WHEN $5 = 'running' THEN lease_until END,"
      " lease_token = CASE WHEN $5 = 'running' THEN lease_token END"
      " WHERE sweep_id = $1 AND lo = $2",
      k.sweep_id, i64(k.lo), ok, bad, state);
  if (state == "queued") tx.exec(std::string("NOTIFY ") + kWorkChannel);
  if (state == "done" || state == "cancelled") out.ended = end_if_settled(tx, k.sweep_id, now_ms);
  tx.commit();
  return out;
}

Removal cancel_or_delete_sweep(pqxx::connection_base& c, const std::string& id,
                               std::int64_t now_ms) {
  pqxx::work tx(c);
  auto rows = tx.exec_params("SELECT finished_ms IS NOT NULL FROM sweeps WHERE id = $1", id);
  if (rows.empty()) return Removal::missing;
  if (rows[0][0].as<bool>()) {
    tx.exec_params("DELETE FROM sweep_points WHERE sweep_id = $1", id);
    tx.exec_params("DELETE FROM sweeps WHERE id = $1", id);  // and its chunks
    tx.commit();
    return Removal::deleted;
  }
  // Queued chunks first, then the sweep's row (the lock order above).
  tx.exec_params(
      "UPDATE sweep_chunks SET state = 'cancelled' WHERE sweep_id = $1 AND state = 'queued'", id);
  tx.exec_params("UPDATE sweeps SET status = 'cancelled' WHERE id = $1 AND finished_ms IS NULL",
                 id);
  end_if_settled(tx, id, now_ms);
  tx.exec_params("SELECT pg_notify($1, $2)", std::string(kCancelChannel), id);
  tx.commit();
  return Removal::cancelled;
}

std::vector<std::int64_t> renew_chunks(pqxx::transaction_base& tx, const std::string& node,
                                       double lease_s, const std::vector<std::int64_t>& tokens) {
  auto rows = tx.exec_params(
      "UPDATE sweep_chunks SET lease_until = clock_timestamp() + make_interval(secs => $2)"
      " WHERE state = 'running' AND lease_owner = $1 AND lease_token = ANY($3::bigint[])"
      " RETURNING lease_token",
      node, lease_s, token_array(tokens));
  std::vector<std::int64_t> held;
  for (const auto& row : rows) held.push_back(row[0].as<std::int64_t>());
  return held;
}

std::size_t rescue_chunks(pqxx::connection_base& c, double restart_grace_s) {
  pqxx::work tx(c);
  if (!tx.exec_params1("SELECT pg_try_advisory_xact_lock($1)", kHousekeepingLock)[0].as<bool>())
    return 0;
  auto r = tx.exec_params(
      "UPDATE sweep_chunks SET state = 'queued', lease_owner = NULL, lease_until = NULL,"
      " lease_token = NULL WHERE state = 'running' AND " +
          rescuable("sweep_chunks", 1),
      restart_grace_s);
  if (r.affected_rows() > 0) tx.exec(std::string("NOTIFY ") + kWorkChannel);
  tx.commit();
  return r.affected_rows();
}

std::vector<std::string> prune_sweeps(pqxx::transaction_base& tx, std::int64_t max_count,
                                      std::int64_t cutoff_ms) {
  // As jobs_to_prune (retention.hpp), over the finished sweeps.
  auto rows = tx.exec_params(
      "WITH doomed AS (SELECT id FROM (SELECT id, finished_ms,"
      "   row_number() OVER (ORDER BY id DESC) AS n FROM sweeps WHERE finished_ms IS NOT NULL) f"
      "   WHERE ($1 > 0 AND f.n > $1) OR f.finished_ms < $2),"
      " points AS (DELETE FROM sweep_points WHERE sweep_id IN (SELECT id FROM doomed))"
      " DELETE FROM sweeps WHERE id IN (SELECT id FROM doomed) RETURNING id",
      max_count, cutoff_ms);
  std::vector<std::string> out;
  for (const auto& row : rows) out.push_back(row[0].as<std::string>());
  return out;
}

}  // namespace otoc::server::pg
