# otoc-server: the HTTP service. One library per folder of src/, each exposing
# only its own folder's headers, so that a file can include only what its
# library links: the direction of the layers is the link graph's.
#
#   model  <- run, observe, engine (the port)
#   engine <- engine/local, store/sqlite (SQLite), engine/postgres (libpqxx)
#   engine, run <- workers;  engine, run, observe, workers <- jobs, sweeps
#   jobs, sweeps <- http <- app (which alone links the engines)
#
# The job and sweep libraries link the port only, never an implementation,
# and not each other; libpqxx and SQLite each appear in one library's link
# line. A library so the tests can run the real app in-process, and a thin
# executable that only wires it to the OS.
find_package(spdlog REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(Threads REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
pkg_check_modules(PQXX REQUIRED IMPORTED_TARGET libpqxx)

# A library of the folder src/DIR: its sources, its folder as its public
# include directory, and the libraries it may include from.
function(otoc_server_library name dir)
  cmake_parse_arguments(L "" "" "SOURCES;PUBLIC;PRIVATE" ${ARGN})
  list(TRANSFORM L_SOURCES PREPEND "src/${dir}/")
  add_library(${name} STATIC ${L_SOURCES})
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src/${dir})
  target_link_libraries(${name} PUBLIC ${L_PUBLIC} PRIVATE ${L_PRIVATE} otoc::flags)
endfunction()

otoc_server_library(otoc_server_model model
  SOURCES job.cpp job_view.cpp ids.cpp event_ring.cpp retention.cpp stored_result.cpp
          idempotency.cpp
  PUBLIC otoc::codec nlohmann_json::nlohmann_json Threads::Threads)
otoc_server_library(otoc_server_observe observe
  SOURCES metrics.cpp logging.cpp
  PUBLIC otoc_server_model spdlog::spdlog)
target_include_directories(otoc_server_observe PUBLIC include)
target_compile_definitions(otoc_server_observe PRIVATE OTOC_VERSION="${PROJECT_VERSION}")
otoc_server_library(otoc_server_run run SOURCES run_solve.cpp budget.cpp PUBLIC otoc_server_model)

# The port: the queue engine (and the store under the local engine).
otoc_server_library(otoc_server_engine engine SOURCES engine.cpp PUBLIC otoc_server_model)

# A migrations/ folder of numbered .sql files, compiled into `target`.
function(otoc_server_migrations target dir ns)
  file(GLOB sql CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/${dir}/migrations/*.sql")
  set(out "${CMAKE_CURRENT_BINARY_DIR}/${target}_migrations.cpp")
  add_custom_command(OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DDIR=${CMAKE_CURRENT_SOURCE_DIR}/src/${dir}/migrations
            -DOUT=${out} -DNS=${ns} -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_sql.cmake
    DEPENDS ${sql} ${CMAKE_CURRENT_SOURCE_DIR}/embed_sql.cmake VERBATIM)
  target_sources(${target} PRIVATE ${out})
endfunction()

otoc_server_library(otoc_server_local engine/local
  SOURCES local_engine.cpp
  PUBLIC otoc_server_engine
  PRIVATE spdlog::spdlog)
otoc_server_library(otoc_server_sqlite store/sqlite
  SOURCES sqlite_schema.cpp sqlite_store.cpp
  PUBLIC otoc_server_engine
  PRIVATE SQLite::SQLite3 spdlog::spdlog)
otoc_server_migrations(otoc_server_sqlite store/sqlite otoc::server::sqlite)
otoc_server_library(otoc_server_postgres engine/postgres
  SOURCES pg_schema.cpp pg_pool.cpp pg_writer.cpp pg_queue.cpp pg_sweeps.cpp pg_engine.cpp
  PUBLIC otoc_server_engine
  PRIVATE PkgConfig::PQXX spdlog::spdlog)
otoc_server_migrations(otoc_server_postgres engine/postgres otoc::server::pg)

# One pool of workers; the job and sweep services are its sources.
otoc_server_library(otoc_server_workers workers
  SOURCES worker_pool.cpp
  PUBLIC otoc_server_engine otoc_server_run
  PRIVATE spdlog::spdlog)
otoc_server_library(otoc_server_jobs jobs
  SOURCES jobs.cpp job_runs.cpp job_events.cpp job_query.cpp
  PUBLIC otoc_server_engine otoc_server_run otoc_server_observe otoc_server_workers)
otoc_server_library(otoc_server_sweeps sweeps
  SOURCES sweeps.cpp sweep_points.cpp
  PUBLIC otoc_server_engine otoc_server_run otoc_server_observe otoc_server_workers)
otoc_server_library(otoc_server_http http
  SOURCES router.cpp controllers.cpp sweep_controllers.cpp openapi.cpp http_server.cpp
          static_files.cpp
  PUBLIC otoc_server_jobs otoc_server_sweeps PkgConfig::HTTPLIB)
target_compile_definitions(otoc_server_http PRIVATE OTOC_VERSION="${PROJECT_VERSION}")
# The OpenAPI document's own part (operations and the service's bodies) as
# JSON, compiled in; openapi.cpp adds the codec's schemas to it.
set(otoc_openapi_out "${CMAKE_CURRENT_BINARY_DIR}/openapi_document.cpp")
add_custom_command(OUTPUT ${otoc_openapi_out}
  COMMAND ${CMAKE_COMMAND} -DIN=${CMAKE_CURRENT_SOURCE_DIR}/src/http/openapi.json
          -DOUT=${otoc_openapi_out} -DNAME=kOpenApiDocument
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_text.cmake
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/http/openapi.json
          ${CMAKE_CURRENT_SOURCE_DIR}/embed_text.cmake VERBATIM)
target_sources(otoc_server_http PRIVATE ${otoc_openapi_out})

otoc_server_library(otoc_server app
  SOURCES config.cpp app.cpp
  PUBLIC otoc_server_http
  PRIVATE otoc_server_local otoc_server_sqlite otoc_server_postgres)
target_include_directories(otoc_server PUBLIC include)
add_library(otoc::server ALIAS otoc_server)

add_executable(otoc-server main.cpp)
target_link_libraries(otoc-server PRIVATE otoc::server otoc::flags)
