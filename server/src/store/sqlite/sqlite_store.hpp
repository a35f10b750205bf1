// The SQLite store: the one node's durable record (jobs, sweeps, points).
#pragma once

#include <filesystem>
#include <memory>

#include "store.hpp"

namespace otoc::server {

// data_dir/otoc.db, created if missing and migrated to the current schema;
// data_dir/otoc.lock keeps a second server out. Throws StoreError, also for
// a database written by a newer otoc-server.
std::unique_ptr<Store> open_sqlite_store(const std::filesystem::path& data_dir);

}  // namespace otoc::server
