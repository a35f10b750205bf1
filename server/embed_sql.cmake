# Compiles a folder of numbered migrations (NNNN_name.sql, the first line
# "-- what it does") into C++: cmake -DDIR=... -DOUT=... -DNS=... -P embed_sql.cmake
# writes OUT, defining NS::migrations(), the files in order, each its
# version, that first line and its text.
file(GLOB files "${DIR}/*.sql")
list(SORT files)
set(body "")
foreach(f IN LISTS files)
  get_filename_component(name "${f}" NAME)
  string(REGEX MATCH "^([0-9]+)_" _ "${name}")
  math(EXPR version "${CMAKE_MATCH_1}")
  file(READ "${f}" sql)
  string(REGEX MATCH "^-- ([^\n]*)" _ "${sql}")
  set(about "${CMAKE_MATCH_1}")
  string(APPEND body "    {${version}, R\"otoc_sql(${about})otoc_sql\", R\"otoc_sql(${sql})otoc_sql\"},\n")
endforeach()
file(WRITE "${OUT}" "// Generated from ${DIR} by server/embed_sql.cmake: edit the .sql files.\n"
  "#include \"sql_migration.hpp\"\n\nnamespace ${NS} {\n\n"
  "std::span<const SqlMigration> migrations() {\n"
  "  static constexpr SqlMigration kFiles[] = {\n${body}  };\n  return kFiles;\n}\n\n}  // namespace ${NS}\n")
