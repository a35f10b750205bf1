// The tables of the spec documents: one row per field (its key, JSON type,
// description, where it applies, whether it is required, and where in the C++
// spec it goes), read by both the strict parser and the JSON Schema generator,
// so that the schema says what the parser takes. A field's bounds are the
// core's (field_bound(), control_bound()), its default the core's default spec
// at the field's pointer: neither is written here.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "members.hpp"
#include "otoc/spec.hpp"
#include "otoc/validate.hpp"
#include "reader.hpp"

namespace otoc::codec::detail {

using nlohmann::json;

// What a field's reading and description depend on beyond the field: which
// document it is in (a problem spec of a kind, or a simulation of a model),
// and, inside an initial guess or a simulation's control, which one.
struct Scope {
  std::optional<ProblemKind> problem;            // a problem spec's problem
  ModelKind model = ModelKind::game;             // the model its game and initial state belong to
  GuessKind guess = GuessKind::zero;             // inside an initial guess: its type
  RewardKind reward = RewardKind::power;         // inside objective.reward: its type
  ProblemKind control = ProblemKind::incentive;  // inside a simulation's control: its problem
  const char* owner = "";          // the document in words, for "the game model has no o"
  const json* defaults = nullptr;  // the document with every default, for schema defaults

  bool opinion() const { return model == ModelKind::opinion; }
  const Bound* bound(const std::string& pointer) const {
    return problem ? field_bound(*problem, pointer) : field_bound(model, pointer);
  }
};

enum class Kind {
  number,   // a JSON number into a double (or, with optional_number, a std::optional<double>)
  integer,  // a JSON number with no fraction into an int
  payoffs,  // [R, S, T, P]
  numbers,  // an array of numbers
  choice,   // one of names(scope), by index
  object,   // an object whose fields (the same table type) go into the same target
  nested,   // anything else: a document of another table, read and described by its functions
};

template <class T>
struct Field {
  const char* key;
  Kind kind;
  const char* description;
  // Where it applies (nullptr: everywhere). Where it does not, it is refused
  // with forbidden(scope), or as an unknown field when that is nullptr.
  bool (*applies)(const Scope&) = nullptr;
  std::string (*forbidden)(const Scope&) = nullptr;
  bool required = false;  // where it applies
  // Read elsewhere before the table is walked (a document's problem, model or
  // type, on which the rest depends); the walk only marks it known, and the
  // schema of each variant holds its value, names(scope)[variant(scope)].
  bool discriminator = false;
  int (*variant)(const Scope&) = nullptr;
  // A field that may not be given together with this one.
  const char* excludes = nullptr;

  // Where the value goes, by kind.
  double& (*number)(T&) = nullptr;
  std::optional<double>& (*optional_number)(T&) = nullptr;
  int& (*integer)(T&) = nullptr;
  Payoffs& (*payoffs)(T&) = nullptr;
  std::vector<double>& (*numbers)(T&) = nullptr;
  const std::vector<std::string>& (*names)(const Scope&) = nullptr;
  void (*choose)(T&, int index) = nullptr;
  const std::vector<Field<T>>* fields = nullptr;
  // Reads parent.field(key) (a nested field's own key, self.key).
  void (*read)(Reader& parent, const Field& self, T&, const Scope&) = nullptr;
  json (*schema)(const Scope&, const std::string& pointer) = nullptr;
  // The bound of a number (of each number, for numbers) when it is not the
  // core's field_bound at the field's pointer: a control value's.
  std::optional<Bound> (*bound)(const Scope&) = nullptr;
};

// ------------------------------------------------------------------ parsing

template <class T>
void read_fields(Reader& r, const std::vector<Field<T>>& fields, T& target, const Scope& scope) {
  for (const Field<T>& f : fields) {
    if (f.discriminator) {
      r.field(f.key);
      continue;
    }
    if (f.applies && !f.applies(scope)) {
      if (f.forbidden) r.forbid(f.key, f.forbidden(scope));
      continue;
    }
    switch (f.kind) {
      case Kind::number:
        if (f.optional_number) {
          if (r.has(f.key)) {
            double v = 0;
            r.number(f.key, v);
            f.optional_number(target) = v;
          } else {
            r.field(f.key);
          }
        } else {
          r.number(f.key, f.number(target), f.required);
        }
        break;
      case Kind::integer: r.integer(f.key, f.integer(target)); break;
      case Kind::payoffs: r.payoffs(f.key, f.payoffs(target), f.required); break;
      case Kind::numbers: r.numbers(f.key, f.numbers(target), f.required); break;
      case Kind::choice:
        if (int i = r.choice(f.key, f.names(scope), f.required); i >= 0) f.choose(target, i);
        break;
      case Kind::object: {
        Reader sub = r.object(f.key, f.required);
        read_fields(sub, *f.fields, target, scope);
        sub.finish();
        break;
      }
      case Kind::nested: f.read(r, f, target, scope); break;
    }
  }
}

// ------------------------------------------------------------------- schema

json bound_schema(const Bound&);  // minimum, exclusiveMinimum, ... of a Bound

template <class T>
json object_schema(const std::vector<Field<T>>& fields, const Scope& scope,
                   const std::string& pointer);

template <class T>
json field_schema(const Field<T>& f, const Scope& scope, const std::string& pointer) {
  json s;
  auto bound = [&]() -> std::optional<Bound> {
    if (f.bound) return f.bound(scope);
    if (const Bound* b = scope.bound(pointer)) return *b;
    return std::nullopt;
  };
  switch (f.kind) {
    case Kind::number:
    case Kind::integer:
      s = {{"type", f.kind == Kind::integer ? "integer" : "number"}};
      if (auto b = bound()) s.update(bound_schema(*b));
      break;
    case Kind::payoffs:
      s = {{"type", "array"},
           {"items", {{"type", "number"}}},
           {"minItems", 4},
           {"maxItems", 4},
           {"examples", {{4.5, 4, 3, 3}}}};
      break;
    case Kind::numbers: {
      json item = {{"type", "number"}};
      if (auto b = bound()) item.update(bound_schema(*b));
      s = {{"type", "array"}, {"items", item}};
      break;
    }
    case Kind::choice:
      if (f.discriminator)
        s = {{"const", f.names(scope).at(static_cast<std::size_t>(f.variant(scope)))}};
      else
        s = {{"enum", f.names(scope)}};
      break;
    case Kind::object: s = object_schema(*f.fields, scope, pointer); break;
    case Kind::nested: s = f.schema(scope, pointer); break;
  }
  s["description"] = f.description;
  if (!f.required && scope.defaults && f.kind != Kind::object) {
    const json::json_pointer at(pointer);
    if (scope.defaults->contains(at)) s["default"] = (*scope.defaults)[at];
  }
  return s;
}

// A table as a JSON Schema object: its fields that apply in `scope`, the
// required ones required, nothing else allowed.
template <class T>
json object_schema(const std::vector<Field<T>>& fields, const Scope& scope,
                   const std::string& pointer) {
  json properties = json::object();
  json required = json::array();
  json exclusions = json::array();
  for (const Field<T>& f : fields) {
    if (f.applies && !f.applies(scope)) continue;
    properties[f.key] = field_schema(f, scope, pointer + "/" + pointer_token(f.key));
    if (f.required) required.push_back(f.key);
    if (f.excludes) exclusions.push_back({{"not", {{"required", {f.key, f.excludes}}}}});
  }
  json s = {{"type", "object"}, {"properties", properties}, {"additionalProperties", false}};
  if (!required.empty()) s["required"] = required;
  if (exclusions.size() == 1) s.update(exclusions[0]);
  if (exclusions.size() > 1) s["allOf"] = exclusions;
  return s;
}

}  // namespace otoc::codec::detail
