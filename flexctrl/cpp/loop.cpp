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

#include "rk4.hpp"
#include "stack.hpp"

#include <eigenpy/eigenpy.hpp>

#include <exception>
#include <stdexcept>

namespace {

namespace bp = boost::python;
using flexctrl::ConstRef;
using flexctrl::Matrix;
using flexctrl::Rk4Core;
using flexctrl::Vector;
using flexctrl::VSStack;

// Periods i0 <= i < i1 (times: the run's grid; row j of fa, fm, fb belongs to period
// i0 + j) from the state y0 and the measured base acceleration a0 at t_{i0}. Returns
// (done, Y, TAU, A, LOG, y, a): the periods run, their rows (the first `done` of each
// block), and the state and base acceleration at t_{i0 + done}.
bp::tuple run_periods(VSStack &stack, Rk4Core &plant, const Vector &times, int i0, int i1,
                      const Vector &y0, const Vector &a0, const Matrix &fa, const Matrix &fm,
                      const Matrix &fb, const Vector &y_center, const Vector &y_bound) {
  const Eigen::Index nq = plant.nq(), nv = plant.nv(), k = a0.size(), n = nv - k;
  const Eigen::Index P = i1 - i0;
  if (i0 < 0 || P < 0 || i1 >= times.size() || y0.size() != nq + nv || k <= 0 || n <= 0 ||
      fa.rows() != P || fm.rows() != P || fb.rows() != P || fa.cols() != k ||
      fm.cols() != k || fb.cols() != k || y_center.size() != nq + nv ||
      y_bound.size() != nq + nv)
    throw std::invalid_argument(
        "run_periods: times (> i1), y0, y_center, y_bound (nq + nv), a0 (k), "
        "fa, fm, fb (i1 - i0 rows, k columns)");
  Matrix Y(P, nq + nv), TAU(P, n), A(P, k), LOG;
  Vector y = y0, a = a0;
  Eigen::Index done = 0;
  for (; done < P; ++done) {
    const Eigen::Index i = i0 + done;
    Vector out;
    try {
      out = stack.step(ConstRef(y.head(nq)), ConstRef(y.tail(nv)), ConstRef(a));
    } catch (const std::exception &) {
      break;  // Python's own call raises it again and reports it
    }
    if (!out.head(n).allFinite()) break;
    if (done == 0) LOG.resize(P, out.size());
    if (out.size() != LOG.cols()) break;  // cannot happen: one layout per stack
    Y.row(done) = y.transpose();
    TAU.row(done) = out.head(n).transpose();
    A.row(done) = a.transpose();
    LOG.row(done) = out.transpose();
    const double h = times[i + 1] - times[i];
    const Vector next = plant.step_measured(y, h, ConstRef(fa.row(done).transpose()),
                                            ConstRef(fm.row(done).transpose()),
                                            ConstRef(fb.row(done).transpose()),
                                            ConstRef(out.head(n)));
    if (!((next.head(nq + nv) - y_center).array().abs() <= y_bound.array()).all()) break;
    y = next.head(nq + nv);
    a = next.segment(nq + nv, k);  // v_dot's base rows, as the Python loop's [:k]
  }
  return bp::make_tuple(static_cast<long>(done), Y, TAU, A, LOG, y, a);
}

}  // namespace

void register_loop() {
  bp::def("run_periods", &run_periods,
          bp::args("stack", "plant", "times", "i0", "i1", "y0", "a0", "fa", "fm", "fb",
                   "y_center", "y_bound"));
}
