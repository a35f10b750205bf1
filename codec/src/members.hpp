// The tables of the documents otoc writes (a result, an iterate, a summary,
// ...): one row per member, with its JSON Schema, its description, whether it
// is always there and how it is written. to_json() writes a document from its
// table and the schema generator describes the same table, so that every
// member written is described and a member described as always there is.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace otoc::codec::detail {

using nlohmann::json;

template <class T>
struct Member {
  const char* key;
  json (*schema)();  // refs to other schemas as "#/$defs/Name"
  const char* description;
  json (*write)(const T&);
  bool (*present)(const T&) = nullptr;  // nullptr: always, so required
};

template <class T>
void write_members(const std::vector<Member<T>>& members, const T& value, json& out) {
  for (const Member<T>& m : members)
    if (!m.present || m.present(value)) out[m.key] = m.write(value);
}

template <class T>
json write_members(const std::vector<Member<T>>& members, const T& value) {
  json out = json::object();
  write_members(members, value, out);
  return out;
}

// Adds a table's members to an object schema.
template <class T>
void describe_members(const std::vector<Member<T>>& members, json& schema) {
  if (!schema.contains("properties")) {
    schema["type"] = "object";
    schema["properties"] = json::object();
    schema["additionalProperties"] = false;
  }
  for (const Member<T>& m : members) {
    json s = m.schema();
    s["description"] = m.description;
    schema["properties"][m.key] = std::move(s);
    if (!m.present) schema["required"].push_back(m.key);
  }
}

template <class T>
json members_schema(const std::vector<Member<T>>& members, const char* description) {
  json s = {{"description", description}};
  describe_members(members, s);
  return s;
}

// The names of every value of an enum (kSolveStatuses, ...), by its name().
template <class E, std::size_t N>
std::vector<std::string> names_of(const E (&values)[N]) {
  std::vector<std::string> out;
  for (E v : values) out.push_back(name(v));
  return out;
}

// The same, made once: what a parser compares its input with.
template <const auto& values>
const std::vector<std::string>& enum_names() {
  static const std::vector<std::string> names = names_of(values);
  return names;
}

// The index of `v` in a list of every value of its enum.
template <class E, std::size_t N>
int index_of(const E (&values)[N], E v) {
  for (std::size_t i = 0; i < N; ++i)
    if (values[i] == v) return static_cast<int>(i);
  return -1;
}

// Small schemas the tables are written with.
inline json ref(const std::string& name) { return {{"$ref", "#/$defs/" + name}}; }
inline json type(const char* t) { return {{"type", t}}; }
inline json array_of(json items) { return {{"type", "array"}, {"items", std::move(items)}}; }
inline json nullable(const json& s) {
  if (s.size() == 1 && s.contains("type") && s["type"].is_string())
    return {{"type", {s["type"], "null"}}};
  return {{"oneOf", {s, type("null")}}};
}
inline json names_enum(const std::vector<std::string>& names) { return {{"enum", names}}; }

}  // namespace otoc::codec::detail
