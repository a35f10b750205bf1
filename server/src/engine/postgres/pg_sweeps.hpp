// A sweep's points across the nodes of one PostgreSQL database,
// as the job queue does it for jobs (pg_queue.hpp): a sweep is stored with
// its chunks, index ranges [lo, hi) of its points; an idle worker's node
// claims the oldest queued chunk (FOR UPDATE SKIP LOCKED) under a lease the
// node's heartbeat renews and housekeeping rescues once it expires; the
// chunk's points are written under the lease's token, and the write that
// settles a sweep's last chunk ends the sweep in its own transaction.
// The primitives pg_engine.cpp runs: each runs in one transaction on the
// connection given and throws what libpqxx throws.
//
// Locks, always in this order within a transaction, so that no two wait on
// each other: a claim or a cancel locks queued chunks, then the sweep's row;
// a chunk's last write locks the sweep's row, then its own running chunk.
#pragma once

#include <cstdint>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <pqxx/pqxx>

#include "engine.hpp"

namespace otoc::server::pg {

void insert_sweep(pqxx::connection_base&, const SweepRecord&, std::size_t chunk_points);

// WHERE clauses over `sweeps s`, with the sweep's counts from its chunks.
std::vector<EngineSweep> select_sweeps(pqxx::transaction_base&, const std::string& where,
                                       const std::string& tail = {});

// The oldest queued chunk, claimed: its attempts counted, its points without a row listed.
std::optional<SweepChunk> claim_chunk(pqxx::connection_base&, const std::string& node,
                                      double lease_s, std::int64_t now_ms);

ChunkWrite write_chunk(pqxx::connection_base&, const std::string& node, const SweepChunk&,
                       const std::vector<ChunkPoint>&, ChunkEnd, std::int64_t now_ms);

Removal cancel_or_delete_sweep(pqxx::connection_base&, const std::string& id, std::int64_t now_ms);

// Renews the leases of the chunks `node` holds whose tokens are in `tokens`
// (the chunks its sweep service has; in the heartbeat's transaction): a
// claim whose answer was lost, held in the database but solved by nobody,
// expires and is rescued, as renew_leases does it for jobs.
// The tokens of those still held (the others were rescued, or ended).
std::vector<std::int64_t> renew_chunks(pqxx::transaction_base&, const std::string& node,
                                       double lease_s, const std::vector<std::int64_t>& tokens);

// Running chunks whose lease has expired, queued again (NOTIFYs the
// workers); under the housekeeping lock, so one node at a time, with
// rescue()'s grace after a restart. How many.
std::size_t rescue_chunks(pqxx::connection_base&, double restart_grace_s = 0);

// Finished sweeps beyond the retention policy, with their points and chunks.
std::vector<std::string> prune_sweeps(pqxx::transaction_base&, std::int64_t max_count,
                                      std::int64_t cutoff_ms);

}  // namespace otoc::server::pg
