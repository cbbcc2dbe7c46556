// The levels' methods of a hierarchical solve as Python gives them (the codes and
// parameters of flexctrl.solvers.HierarchicalSolver.native_codes()): for hierarchy.cpp
// and stack.cpp.
#pragma once

#include "hierarchy.hpp"

#include <boost/python.hpp>

#include <stdexcept>
#include <vector>

namespace flexctrl {

inline std::vector<Method> methods_from_python(const boost::python::list &kinds,
                                               const boost::python::list &params) {
  namespace bp = boost::python;
  const bp::ssize_t L = bp::len(kinds);
  if (L < 1 || bp::len(params) != L)
    throw std::invalid_argument("one kind and one parameter per level, at least one level");
  std::vector<Method> out;
  for (bp::ssize_t i = 0; i < L; ++i) {
    const int kind = bp::extract<int>(kinds[i]);
    if (kind < EXACT || kind > DAMPED) throw std::invalid_argument("unknown level kind");
    out.push_back({static_cast<Kind>(kind), bp::extract<double>(params[i])});
  }
  return out;
}

}  // namespace flexctrl
