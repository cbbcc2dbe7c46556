// HierarchySolver: flexctrl.solvers.HierarchicalSolver.solve in one call (the solve
// itself is flexctrl::Hierarchy, hierarchy.hpp).
//
// solve(tasks, identity) reads each TaskRows (a named tuple: name, rows, drift,
// reference, error, metric) through the buffer protocol (float64, any strides) and
// returns [qdd (n), measures (L), scales (L), beta, clamped]. Sizes it cannot solve
// raise ValueError; the Python caller then runs its own path, which names the task.

#include "hierarchy.hpp"
#include "python_levels.hpp"

#include <boost/python.hpp>
#include <eigenpy/eigenpy.hpp>

#include <string>

namespace bp = boost::python;

namespace {

using flexctrl::Level;
using flexctrl::Mat;
using flexctrl::Method;
using flexctrl::Vector;

// A float64 array of any strides, copied into Eigen (the arrays are small).
class Buffer {
public:
  explicit Buffer(PyObject *obj) {
    if (PyObject_GetBuffer(obj, &view_, PyBUF_STRIDES | PyBUF_FORMAT) != 0) {
      PyErr_Clear();
      throw std::invalid_argument("task arrays must support the buffer protocol");
    }
    held_ = true;
    const char *f = view_.format;
    if (view_.itemsize != 8 || f == nullptr ||
        !(std::string(f) == "d" || std::string(f) == "<d" || std::string(f) == "=d"))
      throw std::invalid_argument("task arrays must be float64");
    for (int i = 0; i < view_.ndim; ++i)
      if (view_.strides[i] % 8 != 0)
        throw std::invalid_argument("task arrays must be aligned to their items");
  }
  ~Buffer() {
    if (held_) PyBuffer_Release(&view_);
  }
  Buffer(const Buffer &) = delete;
  Buffer &operator=(const Buffer &) = delete;

  Mat matrix() const {
    if (view_.ndim != 2) throw std::invalid_argument("task rows must be a matrix");
    const Eigen::Index r = view_.shape[0], c = view_.shape[1];
    Mat out(r, c);
    const char *base = static_cast<const char *>(view_.buf);
    for (Eigen::Index i = 0; i < r; ++i)
      for (Eigen::Index j = 0; j < c; ++j)
        out(i, j) = *reinterpret_cast<const double *>(base + i * view_.strides[0] +
                                                      j * view_.strides[1]);
    return out;
  }
  Vector vector() const {
    if (view_.ndim != 1) throw std::invalid_argument("task drift and reference must be vectors");
    const Eigen::Index r = view_.shape[0];
    Vector out(r);
    const char *base = static_cast<const char *>(view_.buf);
    for (Eigen::Index i = 0; i < r; ++i)
      out[i] = *reinterpret_cast<const double *>(base + i * view_.strides[0]);
    return out;
  }

private:
  Py_buffer view_{};
  bool held_ = false;
};

class HierarchySolver {
public:
  HierarchySolver(const bp::list &kinds, const bp::list &params, double rcond)
      : core_(flexctrl::methods_from_python(kinds, params), rcond) {}

  Vector solve(const bp::object &tasks, const bp::object &identity) {
    PyObject *seq = tasks.ptr();
    if (!PySequence_Check(seq)) throw std::invalid_argument("tasks must be a sequence");
    const Py_ssize_t L = PySequence_Size(seq);
    if (L != static_cast<Py_ssize_t>(core_.size()))
      throw std::invalid_argument("one task level per solver level");
    std::vector<Level> levels;
    levels.reserve(L);
    for (Py_ssize_t i = 0; i < L; ++i) {
      bp::object task(bp::handle<>(PySequence_GetItem(seq, i)));
      PyObject *t = task.ptr();
      if (!PyTuple_Check(t) || PyTuple_GET_SIZE(t) < 6)
        throw std::invalid_argument("each task level must be a TaskRows");
      PyObject *rows = PyTuple_GET_ITEM(t, 1);
      Level level{Buffer(rows).matrix(),
                  Buffer(PyTuple_GET_ITEM(t, 3)).vector() - Buffer(PyTuple_GET_ITEM(t, 2)).vector(),
                  std::nullopt, rows == identity.ptr()};
      PyObject *metric = PyTuple_GET_ITEM(t, 5);
      if (metric != Py_None) level.metric = Buffer(metric).matrix();
      if (level.rhs.size() != level.A.rows() ||
          (level.metric && (level.metric->rows() != level.A.rows() ||
                            level.metric->cols() != level.A.rows())))
        throw std::invalid_argument("a task's rows, drift, reference and metric disagree");
      levels.push_back(std::move(level));
    }
    return core_.solve(levels);
  }

private:
  flexctrl::Hierarchy core_;
};

}  // namespace

void register_hierarchy() {
  bp::class_<HierarchySolver, boost::noncopyable>(
      "HierarchySolver", bp::init<const bp::list &, const bp::list &, double>(
                             bp::args("self", "kinds", "params", "rcond")))
      .def("solve", &HierarchySolver::solve, bp::args("self", "tasks", "identity"));
}
