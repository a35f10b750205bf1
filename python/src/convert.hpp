// The codec's JSON values as Python objects (dict, list, str, int, float,
// bool, None), the same values json.loads would give for the text.
#pragma once

#include <pybind11/pybind11.h>

#include <nlohmann/json.hpp>

namespace otoc::python {

template <class Json>
pybind11::object to_python(const Json& j) {
  namespace py = pybind11;
  switch (j.type()) {
    case Json::value_t::null: return py::none();
    case Json::value_t::boolean: return py::bool_(j.template get<bool>());
    case Json::value_t::number_integer: return py::int_(j.template get<std::int64_t>());
    case Json::value_t::number_unsigned: return py::int_(j.template get<std::uint64_t>());
    case Json::value_t::number_float: return py::float_(j.template get<double>());
    case Json::value_t::string: return py::str(j.template get_ref<const std::string&>());
    case Json::value_t::array: {
      py::list out(j.size());
      std::size_t i = 0;
      for (const auto& v : j) out[i++] = to_python(v);
      return out;
    }
    case Json::value_t::object: {
      py::dict out;
      for (const auto& [key, v] : j.items()) out[py::str(key)] = to_python(v);
      return out;
    }
    case Json::value_t::binary:
    case Json::value_t::discarded: break;
  }
  return py::none();
}

}  // namespace otoc::python
