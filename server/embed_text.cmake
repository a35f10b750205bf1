# Compiles a text file into C++: cmake -DIN=... -DOUT=... -DNAME=... -P embed_text.cmake
# writes OUT, defining `const char* const otoc::server::NAME`, the file's text.
file(READ "${IN}" text)
file(WRITE "${OUT}" "// Generated from ${IN} by server/embed_text.cmake: edit that file.\n"
  "namespace otoc::server {\n\nextern const char* const ${NAME};\n"
  "const char* const ${NAME} = R\"otoc_text(${text})otoc_text\";\n\n}  // namespace otoc::server\n")
