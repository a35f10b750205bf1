// The engine of one node (engine.hpp): every job and sweep in memory, their
// queue there too, and the Store (SQLite) as their durable record, written
// before a change shows. A claim is a lease that never runs out (no other
// node could take it over), so nothing is rescued or relayed; a restart
// queues again what was running.
#pragma once

#include <memory>

#include "engine.hpp"
#include "store.hpp"

namespace otoc::server {

std::unique_ptr<Engine> open_local_engine(std::unique_ptr<Store>, NodeOptions);

}  // namespace otoc::server
