// run_periods: control periods of flexctrl.sim.loop._loop with no Python between them,
// for a compiled VS step (VSStack, stack.hpp) driving the Pinocchio plant's C++ RK4
// step (Rk4Core, rk4.hpp), one RK4 step per period. Each period i does what the Python
// loop does, in its order and with the same calls: the step at (q_i, v_i, a_i), the row
// [y_i, tau_i, a_i, log_i], one RK4 step over [t_i, t_{i+1}] with the force's samples
// fa (t_i, from the right), fm (the middle, from the right) and fb (t_{i+1}, from the
// left) and the end acceleration (the accelerometer's next reading a_{i+1}), the state
// bounds. The loop stops *before* a period that would end the run (a non-finite torque,
// a state out of bounds, an exception of the step): Python runs that period again with
// the same calls and says what happened, so a run's messages are written in one place.
//
// The loop releases the GIL while it computes (other Python threads - a Meshcat server, a
// Dask worker's heartbeat - keep running) and takes it back every kSignalPeriods periods
// to let Python handle a signal: Ctrl-C raises KeyboardInterrupt within milliseconds, as it
// would between the Python loop's periods.

#include "rk4.hpp"
#include "stack.hpp"

#include <eigenpy/eigenpy.hpp>

#include <algorithm>
#include <exception>
#include <stdexcept>

namespace {

namespace bp = boost::python;
using flexctrl::ConstRef;
using flexctrl::Matrix;
using flexctrl::Rk4Core;
using flexctrl::Vector;
using flexctrl::VSStack;

constexpr Eigen::Index kSignalPeriods = 200;

// Releases the GIL for its lifetime (taken back on every exit, exceptions included).
class WithoutGil {
public:
  WithoutGil() : state_(PyEval_SaveThread()) {}
  ~WithoutGil() { PyEval_RestoreThread(state_); }
  WithoutGil(const WithoutGil &) = delete;
  WithoutGil &operator=(const WithoutGil &) = delete;

private:
  PyThreadState *state_;
};

// The P = times.size() - 1 periods between the control instants `times` (row j of fa, fm,
// fb belongs to period j) from the state y0 and the measured base acceleration a0 at
// times[0]. Returns (done, Y, TAU, A, LOG, y, a): the periods run, their rows (the first
// `done` of each block), and the state and base acceleration at times[done].
bp::tuple run_periods(VSStack &stack, Rk4Core &plant, const Vector &times, const Vector &y0,
                      const Vector &a0, const Matrix &fa, const Matrix &fm, const Matrix &fb,
                      const Vector &y_center, const Vector &y_bound) {
  const Eigen::Index nq = plant.nq(), nv = plant.nv(), k = a0.size(), n = nv - k;
  const Eigen::Index P = times.size() - 1;
  if (P < 0 || y0.size() != nq + nv || k <= 0 || n <= 0 ||
      k != stack.k() || n != stack.n() ||
      fa.rows() != P || fm.rows() != P || fb.rows() != P || fa.cols() != k ||
      fm.cols() != k || fb.cols() != k || y_center.size() != nq + nv ||
      y_bound.size() != nq + nv)
    throw std::invalid_argument(
        "run_periods: times (P + 1 instants), y0, y_center, y_bound (nq + nv), a0 (k), "
        "fa, fm, fb (P rows, k columns); the stack and the plant of one robot");
  Matrix Y(P, nq + nv), TAU(P, n), A(P, k), LOG;
  Vector y = y0, a = a0;
  Eigen::Index done = 0;
  bool stopped = false;
  while (done < P && !stopped) {
    {
      const WithoutGil unlocked;
      const Eigen::Index until = std::min(P, done + kSignalPeriods);
      for (; done < until; ++done) {
        const Eigen::Index i = done;
        Vector out;
        try {
          out = stack.step(ConstRef(y.head(nq)), ConstRef(y.tail(nv)), ConstRef(a));
        } catch (const std::exception &) {
          stopped = true;  // Python's own call raises it again and reports it
          break;
        }
        if (!out.head(n).allFinite()) {
          stopped = true;
          break;
        }
        if (done == 0) LOG.resize(P, out.size());
        if (out.size() != LOG.cols()) {  // cannot happen: one layout per stack
          stopped = true;
          break;
        }
        Y.row(done) = y.transpose();
        TAU.row(done) = out.head(n).transpose();
        A.row(done) = a.transpose();
        LOG.row(done) = out.transpose();
        const double h = times[i + 1] - times[i];
        const Vector next = plant.step_measured(y, h, ConstRef(fa.row(done).transpose()),
                                                ConstRef(fm.row(done).transpose()),
                                                ConstRef(fb.row(done).transpose()),
                                                ConstRef(out.head(n)));
        if (!((next.head(nq + nv) - y_center).array().abs() <= y_bound.array()).all()) {
          stopped = true;
          break;
        }
        y = next.head(nq + nv);
        a = next.segment(nq + nv, k);  // v_dot's base rows, as the Python loop's [:k]
      }
    }
    if (PyErr_CheckSignals() != 0) bp::throw_error_already_set();  // e.g. KeyboardInterrupt
  }
  return bp::make_tuple(static_cast<long>(done), Y, TAU, A, LOG, y, a);
}

}  // namespace

void register_loop() {
  bp::def("run_periods", &run_periods,
          bp::args("stack", "plant", "times", "y0", "a0", "fa", "fm", "fb", "y_center",
                   "y_bound"));
}
