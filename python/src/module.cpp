// otoc._otoc: the core and the codec for Python (the package `otoc` wraps it).
//
// Specs arrive as JSON text, which the Python side writes with json.dumps:
// a dict then meets the reader the CLI and the server use (codec), with the
// same errors and pointers as the same document in a file. Results stay C++
// objects whose arrays NumPy views in place, kept alive by the arrays; every
// other field of a result reaches Python through the codec's JSON of it.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <atomic>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "convert.hpp"
#include "otoc/codec/codec.hpp"
#include "otoc/codec/json_text.hpp"
#include "otoc/codec/presets.hpp"
#include "otoc/codec/sweep.hpp"
#include "otoc/memory.hpp"
#include "otoc/solver.hpp"
#include "watch.hpp"

namespace py = pybind11;

namespace otoc::python {
namespace {

using nlohmann::json;

// A spec document from its JSON text; a {"preset", "overrides"} body becomes
// the preset's spec with the overrides merged in (codec::expand_preset), as
// the service takes it.
json read_document(const std::string& text, const char* kind) {
  return codec::expand_preset(codec::parse_json_text(text), kind);
}

// Restores the moved-out arrays of a result when the scope ends.
template <class T>
class Stash {
 public:
  explicit Stash(T& slot) : slot_(slot), kept_(std::move(slot)) { slot_ = T{}; }
  ~Stash() { slot_ = std::move(kept_); }
  Stash(const Stash&) = delete;
  Stash& operator=(const Stash&) = delete;

 private:
  T& slot_;
  T kept_;
};

// A solve as Python holds it: the spec as solved, the result, and the
// codec's JSON of the result without its arrays.
struct Solved {
  ProblemSpec spec;
  SolveResult result;
  json document;
};

// The codec's document of a result with its arrays left out: they are moved
// out for the call (Python views them in place), so that every other field
// comes from the one serialiser.
json document_without_arrays(SolveResult& r, const ProblemSpec& spec) {
  json j;
  {
    Stash a(r.trajectory), b(r.after);
    Stash c(r.u), d(r.lambda_x), e(r.lambda_n), f(r.lambda_o), g(r.switching_function),
        h(r.switching_times);
    j = codec::to_json(r, codec::provenance(spec));
  }
  j.erase("trajectory");
  j.erase("after");
  j.erase("switching_times");
  j["spec"] = codec::to_json(spec);
  return j;
}

struct Simulated {
  SimulationSpec spec;
  SimulationResult result;
  json document;
};

json document_without_arrays(SimulationResult& r, const SimulationSpec& spec) {
  json j;
  {
    Stash a(r.trajectory);
    Stash b(r.u);
    j = codec::to_json(r, codec::provenance(spec));
  }
  j.erase("trajectory");
  j["spec"] = codec::to_json(spec);
  return j;
}

// A read-only NumPy view of `v`, kept alive by `owner` (the Python object of
// the result that holds v).
py::array view(const std::vector<double>& v, const py::object& owner) {
  py::array a(py::dtype::of<double>(), {static_cast<py::ssize_t>(v.size())},
              {static_cast<py::ssize_t>(sizeof(double))}, v.empty() ? nullptr : v.data(),
              v.empty() ? py::object() : owner);
  a.attr("setflags")(py::arg("write") = false);
  return a;
}

// A member the codec's JSON has only when it is not empty (o, lambda_o).
py::object view_if_any(const std::vector<double>& v, const py::object& owner) {
  return v.empty() ? py::object(py::none()) : py::object(view(v, owner));
}

py::dict trajectory_views(const Trajectory& t, const py::object& owner, const char* prefix) {
  const std::string p = prefix;
  py::dict out;
  out[py::str(p + "t")] = view(t.t, owner);
  out[py::str(p + "x")] = view(t.x, owner);
  out[py::str(p + "n")] = view(t.n, owner);
  out[py::str(p + "o")] = view_if_any(t.o, owner);
  return out;
}

py::dict solved_arrays(const py::object& self) {
  const SolveResult& r = self.cast<const Solved&>().result;
  py::dict out = trajectory_views(r.trajectory, self, "");
  out["u"] = view(r.u, self);
  out["lambda_x"] = view(r.lambda_x, self);
  out["lambda_n"] = view(r.lambda_n, self);
  out["lambda_o"] = view_if_any(r.lambda_o, self);
  // As in codec::to_json: the switching function and its times come together.
  const bool switching = !r.switching_function.empty();
  out["switching_function"] = switching ? py::object(view(r.switching_function, self)) : py::none();
  out["switching_times"] = switching ? py::object(view(r.switching_times, self)) : py::none();
  for (auto [key, value] : trajectory_views(r.after, self, "after_")) out[key] = value;
  return out;
}

std::string solved_json(const Solved& s, int indent) {
  json j = codec::to_json(s.result, codec::provenance(s.spec));
  j["spec"] = codec::to_json(s.spec);
  return j.dump(indent);
}

py::object solve(const std::string& text, const py::object& callback) {
  Channel ch;
  std::unique_ptr<Solved> out;
  const bool reporting = !callback.is_none();
  run_watched(ch, callback, [&] {
    auto s = std::make_unique<Solved>();
    s->spec = codec::parse_problem(read_document(text, "solve"));
    SolveHooks hooks;
    hooks.cancel_requested = [&ch] { return ch.cancelled(); };
    if (reporting) {
      hooks.on_iteration = [&ch](const IterationRecord& r) {
        ch.report("iteration", codec::to_json(r));
      };
      hooks.on_restart = [&ch](const Restart& r) { ch.report("restart", codec::to_json(r)); };
      hooks.on_start = [&ch](int i, const StartOutcome& o) {
        json j = codec::to_json(o);
        j["index"] = i;
        ch.report("start", std::move(j));
      };
    }
    s->result = otoc::solve(s->spec, hooks);
    s->document = document_without_arrays(s->result, s->spec);
    out = std::move(s);
  });
  return py::cast(std::move(out));
}

py::object simulate(const std::string& text) {
  Channel ch;
  std::unique_ptr<Simulated> out;
  run_watched(ch, py::none(), [&] {
    auto s = std::make_unique<Simulated>();
    s->spec = codec::parse_simulation(read_document(text, "simulate"));
    s->result = otoc::simulate(s->spec);
    s->document = document_without_arrays(s->result, s->spec);
    out = std::move(s);
  });
  return py::cast(std::move(out));
}

// What `otoc regime FILE` prints: the codec's regime and the game's warnings.
py::object regime(const std::string& text) {
  return to_python(codec::regime_result(codec::parse_regime(codec::parse_json_text(text))));
}

// The core's label of every (a0, b0) = (R0 - T0, S0 - P0) for the rest of the
// game in `text` (a regime request): the regime map's cells.
std::vector<std::string> regime_labels(const std::string& text, const std::vector<double>& a0,
                                       const std::vector<double>& b0) {
  if (a0.size() != b0.size()) throw std::invalid_argument("a0 and b0 differ in length");
  Game game = codec::parse_regime(codec::parse_json_text(text));
  std::vector<std::string> labels(a0.size());
  py::gil_scoped_release nogil;
  for (std::size_t i = 0; i < a0.size(); ++i) {
    game.A0 = {a0[i], b0[i], 0, 0};
    labels[i] = classify(game).label;
  }
  return labels;
}

// Points of a sweep solved as `otoc sweep` solves them (codec::solve_point),
// `threads` at a time, only those with index % shards == shard. Returns the
// table's columns, each a list in index order, and with keep = full each
// point's result document (None for a point without one).
py::tuple sweep(const std::string& text, int threads, std::size_t shard, std::size_t shards,
                const py::object& callback) {
  Channel ch;
  std::optional<codec::Sweep> parsed;
  std::vector<std::size_t> indices;
  std::vector<nlohmann::ordered_json> rows;
  std::vector<std::optional<json>> results;
  run_watched(ch, callback, [&] {
    parsed = codec::parse_sweep(codec::parse_json_text(text));
    for (std::size_t i = shard; i < parsed->points(); i += shards) indices.push_back(i);
    rows.resize(indices.size());
    results.resize(indices.size());
    ch.report("points", json(indices.size()));
    SolveHooks hooks;
    hooks.cancel_requested = [&ch] { return ch.cancelled(); };
    std::atomic<std::size_t> next{0};
    std::exception_ptr failure;
    std::mutex failure_mu;
    auto work = [&] {
      for (std::size_t k; !ch.cancelled() && (k = next++) < indices.size();) {
        try {
          codec::SolvedPoint p = codec::solve_point(*parsed, indices[k], hooks);
          rows[k] = std::move(p.row);
          if (p.result) {
            (*p.result)["spec"] =
                codec::to_json(codec::parse_problem(parsed->point_spec(indices[k])));
            results[k] = std::move(p.result);
          }
        } catch (...) {
          std::lock_guard lock(failure_mu);
          if (!failure) failure = std::current_exception();
          return;
        }
        ch.report("point", json(k));
      }
    };
    std::vector<std::thread> pool;
    const auto n = std::min<std::size_t>(static_cast<std::size_t>(threads), indices.size());
    for (std::size_t t = 1; t < n; ++t) pool.emplace_back(work);
    work();
    for (auto& t : pool) t.join();
    if (failure) std::rethrow_exception(failure);
  });
  const std::vector<std::string> columns = codec::point_columns(*parsed);
  py::dict table;
  for (const std::string& c : columns) {
    py::list cells(rows.size());
    for (std::size_t k = 0; k < rows.size(); ++k) cells[k] = to_python(rows[k][c]);
    table[py::str(c)] = std::move(cells);
  }
  py::object full = py::none();
  if (parsed->keep == codec::SweepKeep::full) {
    py::list docs(results.size());
    for (std::size_t k = 0; k < results.size(); ++k)
      docs[k] = results[k] ? to_python(*results[k]) : py::none();
    full = std::move(docs);
  }
  py::list names;
  for (const std::string& c : columns) names.append(c);
  return py::make_tuple(names, table, full);
}

py::list preset_list() {
  py::list out;
  for (const Preset& p : presets()) {
    auto optional = [](const std::optional<double>& v) {
      return v ? py::object(py::float_(*v)) : py::object(py::none());
    };
    py::dict d;
    d["name"] = p.name;
    d["kind"] = p.kind;
    d["description"] = p.description;
    d["spec"] = to_python(p.spec);
    d["published_J"] = optional(p.published_J);
    d["published_theta"] = optional(p.published_theta);
    d["paper_seconds"] = optional(p.paper_seconds);
    d["independent_J"] = optional(p.independent_J);
    out.append(std::move(d));
  }
  return out;
}

// Every value of the enums a result names, as the codec writes them. The
// switches make -Wswitch (an error under OTOC_WERROR) flag a value added to
// the core and missing here.
constexpr SolveStatus kStatuses[] = {SolveStatus::iterations,          SolveStatus::tolerance,
                                     SolveStatus::line_search_stalled, SolveStatus::cancelled,
                                     SolveStatus::breakdown,           SolveStatus::time_limit};
[[maybe_unused]] constexpr bool listed(SolveStatus s) {
  switch (s) {
    case SolveStatus::iterations:
    case SolveStatus::tolerance:
    case SolveStatus::line_search_stalled:
    case SolveStatus::cancelled:
    case SolveStatus::breakdown:
    case SolveStatus::time_limit: return true;
  }
  return false;
}
constexpr Convergence kConvergences[] = {Convergence::converged, Convergence::not_converged,
                                         Convergence::undetermined};
[[maybe_unused]] constexpr bool listed(Convergence c) {
  switch (c) {
    case Convergence::converged:
    case Convergence::not_converged:
    case Convergence::undetermined: return true;
  }
  return false;
}

template <class E, std::size_t N>
std::vector<std::string> names(const E (&values)[N]) {
  std::vector<std::string> out;
  for (E v : values) out.emplace_back(name(v));
  return out;
}

// otoc.InvalidSpec(text, [(pointer, message), ...]), defined in Python.
void raise_invalid(const std::string& text, const std::vector<FieldError>& errors) {
  py::list list;
  for (const FieldError& e : errors) list.append(py::make_tuple(e.pointer, e.message));
  const py::object cls = py::module_::import("otoc._errors").attr("InvalidSpec");
  PyErr_SetObject(cls.ptr(), cls(text, list).ptr());
}

}  // namespace
}  // namespace otoc::python

PYBIND11_MODULE(_otoc, m) {
  using namespace otoc::python;
  m.doc() = "The otoc core and codec (use the package otoc, which wraps this module).";
  // A Python session solves many problems in a row, like the CLI's sweeps.
  otoc::keep_freed_memory();

  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const otoc::InvalidSpec& e) {
      raise_invalid(e.what(), e.errors());
    } catch (const otoc::codec::JsonTextError& e) {
      // The CLI's words for it: "invalid JSON at POINTER: MESSAGE".
      raise_invalid(std::string(e.pointer().empty() ? "" : e.pointer()) + ": " + e.what(),
                    {{e.pointer(), e.what()}});
    }
  });

  py::class_<Solved>(m, "Solved", "A solve's result, held for the views of its arrays.")
      .def("document", [](const Solved& s) { return to_python(s.document); })
      .def("arrays", &solved_arrays)
      .def("to_json", &solved_json, py::arg("indent") = -1);
  py::class_<Simulated>(m, "Simulated", "A simulation's result, held for the views of its arrays.")
      .def("document", [](const Simulated& s) { return to_python(s.document); })
      .def("arrays",
           [](const py::object& self) {
             const otoc::SimulationResult& r = self.cast<const Simulated&>().result;
             py::dict out = trajectory_views(r.trajectory, self, "");
             out["u"] = view_if_any(r.u, self);
             return out;
           })
      .def(
          "to_json",
          [](const Simulated& s, int indent) {
            nlohmann::json j = otoc::codec::to_json(s.result, otoc::codec::provenance(s.spec));
            j["spec"] = otoc::codec::to_json(s.spec);
            return j.dump(indent);
          },
          py::arg("indent") = -1);

  m.def("solve", &solve, py::arg("text"), py::arg("callback") = py::none());
  m.def("simulate", &simulate, py::arg("text"));
  m.def("regime", &regime, py::arg("text"));
  m.def("regime_labels", &regime_labels, py::arg("text"), py::arg("a0"), py::arg("b0"));
  m.def("sweep", &sweep, py::arg("text"), py::arg("threads"), py::arg("shard"), py::arg("shards"),
        py::arg("callback") = py::none());
  m.def(
      "canonical_spec",
      [](const std::string& text, const std::string& kind) {
        const nlohmann::json doc = read_document(text, kind.c_str());
        return to_python(kind == "solve"
                             ? otoc::codec::to_json(otoc::codec::parse_problem(doc))
                             : otoc::codec::to_json(otoc::codec::parse_simulation(doc)));
      },
      py::arg("text"), py::arg("kind"));
  m.def("presets", &preset_list);
  m.def("defaults", [] { return to_python(otoc::codec::defaults()); });
  // A result document as otoc's serialiser writes it (key order, number
  // format). Plain nlohmann parsing: the strict reader would turn 25.0 into 25.
  m.def("canonical_json", [](const std::string& text, int indent) {
    return nlohmann::json::parse(text).dump(indent);
  });
  m.attr("STATUSES") = names(kStatuses);
  m.attr("CONVERGENCES") = names(kConvergences);
  m.attr("HARDWARE_THREADS") = std::max(1u, std::thread::hardware_concurrency());
}
