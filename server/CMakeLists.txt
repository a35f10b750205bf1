# otoc-server: the HTTP service (issue 3). A library so the tests can run the
# real app in-process, and a thin executable that only wires it to the OS.
find_package(spdlog REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(Threads REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
pkg_check_modules(PQXX REQUIRED IMPORTED_TARGET libpqxx)

add_library(otoc_server
  src/config.cpp
  src/logging.cpp
  src/ids.cpp
  src/idempotency.cpp
  src/job.cpp
  src/sqlite_schema.cpp
  src/sqlite_store.cpp
  src/pg_schema.cpp
  src/pg_pool.cpp
  src/pg_store.cpp
  src/pg_queue.cpp
  src/pg_cluster.cpp
  src/pg_sweeps.cpp
  src/run_solve.cpp
  src/stored_result.cpp
  src/event_ring.cpp
  src/job_view.cpp
  src/retention.cpp
  src/jobs.cpp
  src/job_workers.cpp
  src/job_cluster.cpp
  src/metrics.cpp
  src/router.cpp
  src/sweeps.cpp
  src/sweep_cluster.cpp
  src/controllers.cpp
  src/sweep_controllers.cpp
  src/openapi.cpp
  src/http_server.cpp
  src/static_files.cpp
  src/app.cpp)
add_library(otoc::server ALIAS otoc_server)
target_compile_definitions(otoc_server PRIVATE OTOC_VERSION="${PROJECT_VERSION}")
target_include_directories(otoc_server PUBLIC include PRIVATE src)
target_link_libraries(otoc_server
  PUBLIC otoc::codec PkgConfig::HTTPLIB nlohmann_json::nlohmann_json spdlog::spdlog
  PRIVATE SQLite::SQLite3 PkgConfig::PQXX Threads::Threads otoc::flags)

add_executable(otoc-server main.cpp)
target_link_libraries(otoc-server PRIVATE otoc::server otoc::flags)
