// VSStack: one control step of a generic VS controller (flexctrl.controllers.VSController
// with a HierarchicalSolver) in one call - the state (StateKernel), the tasks' rows,
// drifts and references, the hierarchical solve (Hierarchy), the computed torque of
// Eq. (12) and the logged signals - for the tasks whose per-step arithmetic needs
// nothing but the state: an end-tip task holding a fixed point with diagonal gains
// (EndTipTask, PathFollowingTask), an imposed-force task with a constant F_m^des = 0
// (ImposedForceTask), an end-tip task that yields (YieldingEndTipTask), a posture (PostureTask; along pinocchio::difference on joints of a Lie
// group, such as continuous ones). Each task's
// parameters are those it latched at the run's first state (flexctrl/controllers/fused.py
// reads them); the arithmetic is that of the Python tasks, statement by statement (the yield:
// the same law, some products grouped otherwise), so
// the two paths agree to round-off (tests/test_controllers_fused.py).
//
// step(q, v, a_b) returns [tau (n), qdd (n), measures (L), scales (L), beta, clamped,
// end-tip error (m_e), F_m^ref (m_f, 0 without VS), det_A, det_B] (det_A and det_B
// NaN where not logged), then the matrices of det_A and det_B where Python computes
// them (set_logs); a_b is ignored for a predicted base acceleration.
#pragma once

#include "hierarchy.hpp"
#include "python_levels.hpp"
#include "state_kernel.hpp"

#include <pinocchio/algorithm/joint-configuration.hpp>

#include <cmath>
#include <optional>
#include <stdexcept>
#include <vector>

namespace flexctrl {

enum TaskKind { END_TIP = 0, IMPOSED_FORCE = 1, POSTURE = 2 };

struct Task {
  TaskKind kind;
  // end tip: selection S (m x 3), held point (3), diagonal K_p, K_v (m)
  Mat S;
  Vector point, kp, kv;
  // imposed force: base axes (m), G_b (m x m; diagonal g where diagonal), v_b^des (m),
  // static load (m, empty: none), metric (m x m, empty: none)
  std::vector<Eigen::Index> axes;
  Mat G;
  Vector g, v_des, load;
  std::optional<Mat> metric;
  // posture: nominal (the arm's nq - k coordinates), K_p, K_v (n)
  Vector nominal;
  // an end-tip task that yields (YieldingEndTipTask): hand directions U (h x w, in S's rows),
  // blocked base directions Delta (m x w) over the base axes `axes`, their modes'
  // frequencies omega (w), the barrier's gains wall (2 x w), G_b (m x m), the base's
  // coordinates over the axes at the first state (base0), and [K_y, D_y, bound (the
  // tolerance / sqrt(w) of each direction), margin, fade (the stroke over which a
  // modal yield's damping fades, m; 0: none), independence]
  bool yields = false;
  Mat U, Delta, wall, G_yield;
  Mat P, DeltaG;  // I - U U^T (h x h) and Delta^T G_b (w x m), fixed while it yields
  Vector omega, base0, limits;
  Eigen::Index dimension = 0;
};

// One task evaluated: rows (m x n), rhs = reference - drift, its reference and error.
struct Rows {
  Mat A;
  Vector rhs, reference, error;
};

inline double determinant(const Mat &A) {  // as flexctrl.solvers.linalg.determinant
  const Eigen::Index n = A.rows();
  if (n == 1) return A(0, 0);
  if (n == 2) return A(0, 0) * A(1, 1) - A(0, 1) * A(1, 0);
  if (n == 3) {  // a . (b x c)
    const double x0 = A(1, 1) * A(2, 2) - A(1, 2) * A(2, 1);
    const double x1 = A(1, 2) * A(2, 0) - A(1, 0) * A(2, 2);
    const double x2 = A(1, 0) * A(2, 1) - A(1, 1) * A(2, 0);
    return A(0, 0) * x0 + A(0, 1) * x1 + A(0, 2) * x2;
  }
  return A.partialPivLu().determinant();
}

inline double gram_root(const Mat &A) {  // as linalg.gram_root: sqrt(det(A A^T)), A^T A if tall
  if (A.rows() == A.cols()) return std::abs(determinant(A));
  return std::sqrt(std::max(
      flexctrl::gram_determinant(A.rows() < A.cols() ? A : Mat(A.transpose())), 0.0));
}

inline double singularity_measure(const Mat &A) {  // as linalg.singularity_measure
  return A.rows() == A.cols() ? determinant(A) : gram_root(A);
}

class VSStack {

public:
  // kernel: the robot's StateKernel (copied); kinds, params, rcond: the solver's levels
  VSStack(const StateKernel &kernel, bool predicted, const bp::list &kinds,
          const bp::list &params, double rcond)
      : kernel_(kernel), predicted_(predicted),
        hierarchy_(flexctrl::methods_from_python(kinds, params), rcond),
        levels_(hierarchy_.size()) {}

  Eigen::Index k() const { return kernel_.k(); }
  Eigen::Index n() const { return kernel_.n(); }

  void add_end_tip(int level, const Matrix &S, const Vector &point, const Vector &kp,
                   const Vector &kv) {
    if (S.cols() != 3 || point.size() != 3 || kp.size() != S.rows() || kv.size() != S.rows())
      throw std::invalid_argument("end tip: S (m x 3), point (3), K_p and K_v (m)");
    Task t{END_TIP};
    t.S = S;
    t.point = point;
    t.kp = kp;
    t.kv = kv;
    t.dimension = S.rows();
    add(level, std::move(t));
  }

  // YieldingEndTipTask while it yields (its hand_yield; tests/test_tasks_yielding.py)
  void add_yielding_end_tip(int level, const Matrix &S, const Vector &point, const Vector &kp,
                            const Vector &kv, const Matrix &U, const Matrix &Delta,
                            const Vector &omega, const Matrix &wall, const bp::list &axes,
                            const Matrix &G, const Vector &base0,
                            const Vector &limits) {
    const Eigen::Index w = U.cols();
    Task t{END_TIP};
    t.axes = base_axes(axes);
    const Eigen::Index m = static_cast<Eigen::Index>(t.axes.size());
    const Eigen::Index h = S.rows();
    if (S.cols() != 3 || point.size() != 3 || kp.size() != h || kv.size() != h ||
        U.rows() != h || w < 1 || w > h || h > 3 || m > 6 || Delta.rows() != m || Delta.cols() != w ||
        omega.size() != w || wall.rows() != 2 || wall.cols() != w || G.rows() != m || G.cols() != m ||
        base0.size() != m || limits.size() != 6)
      throw std::invalid_argument("yielding end tip: S (h x 3), point (3), K_p, K_v (h), U "
                                  "(h x w), Delta (m x w), omega (w), wall (2 x w), G_b "
                                  "(m x m), base0 (m), limits (6)");
    t.S = S;
    t.point = point;
    t.kp = kp;
    t.kv = kv;
    t.yields = true;
    t.U = U;
    t.Delta = Delta;
    t.omega = omega;
    t.wall = wall;
    t.G_yield = G;
    t.P = Mat::Identity(h, h) - Mat(U) * Mat(U).transpose();
    t.DeltaG = Mat(Delta).transpose() * Mat(G);
    t.base0 = base0;
    t.limits = limits;
    t.dimension = h;
    add(level, std::move(t));
  }

  void add_imposed_force(int level, const bp::list &axes, const Matrix &G, bool diagonal,
                         const Vector &v_des, const Vector &load, const Matrix &metric) {
    Task t{IMPOSED_FORCE};
    t.axes = base_axes(axes);
    const Eigen::Index m = static_cast<Eigen::Index>(t.axes.size());
    if (G.rows() != m || G.cols() != m || v_des.size() != m ||
        (load.size() != 0 && load.size() != m) ||
        (metric.size() != 0 && (metric.rows() != m || metric.cols() != m)))
      throw std::invalid_argument("imposed force: G_b (m x m), v_b_des (m), load (m or 0), "
                                  "metric (m x m or 0 x 0)");
    t.G = G;
    if (diagonal) t.g = G.diagonal();
    t.v_des = v_des;
    t.load = load;
    if (metric.size() != 0) t.metric = Mat(metric);
    t.dimension = m;
    add(level, std::move(t));
  }

  // nominal: the arm's coordinates (nq - k: (cos, sin) for a continuous joint)
  void add_posture(int level, const Vector &nominal, const Vector &kp, const Vector &kv) {
    const Eigen::Index n = kernel_.n();
    if (nominal.size() != kernel_.model().nq - kernel_.k() || kp.size() != n || kv.size() != n)
      throw std::invalid_argument("posture: nominal (nq - k), K_p and K_v (the arm's n)");
    Task t{POSTURE};
    t.nominal = nominal;
    t.kp = kp;
    t.kv = kv;
    t.dimension = n;
    add(level, std::move(t));
  }

  // What is logged: the end-tip task of end_tip_error and det_A (a task of the stack,
  // or -1 with the extra end-tip task given here), the imposed-force task (-1: none, a
  // stack without VS; then neither F_m^ref nor det_A nor det_B), whether det_A
  // (det [J_e; H_bm], the paper's 3 x 3 a . (b x c) included) and det_B (the gram root
  // of [path rows; force rows], path the task index, -1: none) are logged. With
  // det_a_matrix (det_b_matrix) the step appends that matrix (row-major) instead of its
  // measure, which Python then computes as its own step does (LAPACK's LU where it has
  // no closed form: Eigen's would differ by the round-off the matrix's conditioning
  // amplifies).
  void set_logs(int end_tip, const Matrix &S, const Vector &point, int force, bool det_a,
                bool det_a_matrix, int det_b_path, bool det_b_matrix) {
    const Eigen::Index count = static_cast<Eigen::Index>(tasks_.size());
    if (count == 0) throw std::invalid_argument("add the tasks before set_logs");
    for (const std::vector<std::size_t> &members : levels_)
      if (members.empty()) throw std::invalid_argument("every level needs a task");
    if (end_tip >= count || force >= count || det_b_path >= count ||
        (force < 0 && (det_a || det_b_path >= 0)))
      throw std::invalid_argument("log task index out of range");
    if (end_tip >= 0 && tasks_[end_tip].kind != END_TIP)
      throw std::invalid_argument("the logged end-tip task must be an end-tip task");
    if (force >= 0 && tasks_[force].kind != IMPOSED_FORCE)
      throw std::invalid_argument("the logged imposed-force task must be one");
    if (end_tip < 0 && (S.cols() != 3 || point.size() != 3))
      throw std::invalid_argument("the logged end-tip task: S (m x 3), point (3)");
    log_end_tip_ = end_tip;
    log_S_ = S;
    log_point_ = point;
    log_force_ = force;
    det_a_ = det_a;
    det_a_matrix_ = det_a && det_a_matrix;
    det_b_ = det_b_path;
    det_b_matrix_ = det_b_path >= 0 && det_b_matrix;
    configured_ = true;
  }

  Vector step(const ConstRef &q, const ConstRef &v, const ConstRef &a_b) {
    if (!configured_) throw std::invalid_argument("call set_logs before step");
    const Eigen::Index k = kernel_.k(), n = kernel_.n();
    if (predicted_)
      kernel_.evaluate(q, v, Vector::Zero(k), true);
    else
      kernel_.evaluate(q, v, a_b, false);
    const Mat J = kernel_.end_tip_rows();
    std::vector<Rows> rows(tasks_.size());
    for (std::size_t i = 0; i < tasks_.size(); ++i) rows[i] = evaluate(tasks_[i], J, q, v);

    std::vector<flexctrl::Level> levels;
    levels.reserve(levels_.size());
    for (const std::vector<std::size_t> &members : levels_) {
      if (members.size() == 1) {
        const std::size_t i = members[0];
        levels.push_back({rows[i].A, rows[i].rhs, tasks_[i].metric, tasks_[i].kind == POSTURE});
        continue;
      }
      Eigen::Index m = 0;
      bool weighted = true;
      for (const std::size_t i : members) {
        m += tasks_[i].dimension;
        weighted = weighted && tasks_[i].metric.has_value();
      }
      flexctrl::Level level{Mat(m, n), Vector(m), std::nullopt, false};
      if (weighted) level.metric = Mat::Zero(m, m);
      Eigen::Index at = 0;
      for (const std::size_t i : members) {
        const Eigen::Index d = tasks_[i].dimension;
        level.A.middleRows(at, d) = rows[i].A;
        level.rhs.segment(at, d) = rows[i].rhs;
        if (weighted) level.metric->block(at, at, d, d) = *tasks_[i].metric;
        at += d;
      }
      levels.push_back(std::move(level));
    }
    const Vector solved = hierarchy_.solve(levels);
    const Eigen::Index L = static_cast<Eigen::Index>(levels_.size());
    const Vector qdd = solved.head(n);

    const Rows none;  // a stack without VS (the references it is compared with)
    const Rows &force = log_force_ >= 0 ? rows[log_force_] : none;
    Rows tip;
    if (log_end_tip_ < 0) {
      Task t{END_TIP};
      t.S = log_S_;
      t.point = log_point_;
      t.kp = t.kv = Vector::Zero(log_S_.rows());
      tip = evaluate(t, J, q, v);
    }
    const Rows &end_tip = log_end_tip_ < 0 ? tip : rows[log_end_tip_];
    const Eigen::Index me = end_tip.error.size(), mf = force.reference.size();
    Mat A, B;  // [end-tip rows; force rows] of det_A, [path rows; force rows] of det_B
    if (det_a_) {
      A.resize(end_tip.A.rows() + force.A.rows(), n);
      A << end_tip.A, force.A;
    }
    if (det_b_ >= 0) {
      const Rows &path = rows[det_b_];
      B.resize(path.A.rows() + force.A.rows(), n);
      B << path.A, force.A;
    }
    const Eigen::Index head = 2 * n + 2 * L + 2 + me + mf + 2;
    Vector out(head + (det_a_matrix_ ? A.size() : 0) + (det_b_matrix_ ? B.size() : 0));
    // Eq. (12): tau = (H_m [+ H_bm^T G]) qdd + the arm's bias at the base acceleration used
    out.head(n) = kernel_.arm_inertia() * qdd + kernel_.arm_bias();
    out.segment(n, n) = qdd;
    out.segment(2 * n, 2 * L + 2) = solved.tail(2 * L + 2);
    Eigen::Index o = 2 * n + 2 * L + 2;
    out.segment(o, me) = end_tip.error;
    out.segment(o + me, mf) = force.reference;
    o += me + mf;
    out[o] = det_a_ && !det_a_matrix_ ? singularity_measure(A) : kNaN;
    out[o + 1] = det_b_ >= 0 && !det_b_matrix_ ? gram_root(B) : kNaN;
    Eigen::Index at = head;
    if (det_a_matrix_) {
      Eigen::Map<Matrix>(out.data() + at, A.rows(), A.cols()) = A;
      at += A.size();
    }
    if (det_b_matrix_) Eigen::Map<Matrix>(out.data() + at, B.rows(), B.cols()) = B;
    return out;
  }

private:
  // base coordinate indices from a Python list, each checked against k
  std::vector<Eigen::Index> base_axes(const bp::list &axes) const {
    std::vector<Eigen::Index> out;
    for (bp::ssize_t i = 0; i < bp::len(axes); ++i) {
      const Eigen::Index a = bp::extract<Eigen::Index>(axes[i]);
      if (a < 0 || a >= kernel_.k()) throw std::invalid_argument("base axis out of range");
      out.push_back(a);
    }
    return out;
  }

  void add(int level, Task task) {
    if (level < 0 || level >= static_cast<int>(levels_.size()))
      throw std::invalid_argument("level index out of range");
    configured_ = false;  // the logs' task indices are set after the last task
    levels_[level].push_back(tasks_.size());
    tasks_.push_back(std::move(task));
  }

  // the Python task's evaluate(), on the kernel's state
  Rows evaluate(const Task &t, const Mat &J, const ConstRef &q, const ConstRef &v) const {
    const Eigen::Index n = kernel_.n();
    Rows r;
    switch (t.kind) {
      case END_TIP: {  // EndTipTask: S J, S (J_dot q_dot + J_eb a), K_p S e_x - K_v S v_e
        r.A = t.S * J;
        const Vector drift = t.S * kernel_.tip_bias();
        r.error = t.S * (t.point - kernel_.position());
        r.reference = t.kp.cwiseProduct(r.error) - t.kv.cwiseProduct(t.S * kernel_.velocity());
        if (t.yields) yield_reference(t, r, q, v);
        r.rhs = r.reference - drift;
        break;
      }
      case IMPOSED_FORCE: {  // ImposedForceTask: H_bm, C_b, G_b (V_b - V_b^des) + F^st
        const Eigen::Index m = t.dimension;
        const Matrix H_bm = kernel_.coupling();
        r.A.resize(m, n);
        Vector drift(m), dv(m);
        for (Eigen::Index i = 0; i < m; ++i) {
          const Eigen::Index a = t.axes[i];
          r.A.row(i) = H_bm.row(a);
          drift[i] = kernel_.c()[a];
          dv[i] = v[a] - t.v_des[i];
        }
        r.reference = t.g.size() ? Vector(t.g.cwiseProduct(dv)) : Vector(t.G * dv);
        if (t.load.size()) r.reference += t.load;
        r.rhs = r.reference - drift;
        break;
      }
      case POSTURE: {  // PostureTask: I, 0, K_p (q_nom - q) - K_v q_dot
        r.A = Mat::Identity(n, n);
        const Model &model = kernel_.model();
        if (model.nq == model.nv) {
          r.error = t.nominal - q.tail(n);
        } else {  // q_nom (-) q along the joints' group: pinocchio::difference
          Vector target = q;
          target.tail(t.nominal.size()) = t.nominal;
          r.error = pinocchio::difference(model, q, target).tail(n);
        }
        r.reference = t.kp.cwiseProduct(r.error) - t.kv.cwiseProduct(v.tail(n));
        r.rhs = r.reference;
        break;
      }
    }
    return r;
  }

  // YieldingEndTipTask.evaluate's reference along U: the same law, with some products
  // grouped otherwise (Delta^T G_b fixed at the start, A^T Delta summed row by row), so
  // it agrees with Python to round-off (tests/test_tasks_yielding.py: 1e-9 of each
  // signal's range). The small quantities (h, w <= 3 end-tip rows and yield directions,
  // m <= 6 base axes) live in fixed-capacity storage; A^T Delta (n x w) does not.
  void yield_reference(const Task &t, Rows &r, const ConstRef &q, const ConstRef &v) const {
    using Small = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 3, 3>;
    using SmallV = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 3, 1>;
    using BaseV = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 6, 1>;
    const Eigen::Index m = static_cast<Eigen::Index>(t.axes.size());
    const double K_y = t.limits[0], D_y = t.limits[1], bound = t.limits[2],
                 margin = t.limits[3], fade = t.limits[4], independence = t.limits[5];
    const Mat &U = t.U, &Delta = t.Delta;
    const Mat &J = r.A;
    const Eigen::Index w = U.cols();
    const SmallV disp = -(U.transpose() * r.error);
    const SmallV speed = U.transpose() * (t.S * kernel_.velocity());
    SmallV accel = -K_y * disp - D_y * speed;
    const auto H_bm = kernel_.coupling_block();
    Mat AtDelta = Mat::Zero(J.cols(), w);  // A^T Delta, A the VS axes' rows of H_bm
    BaseV v_b(m), shift_b(m);
    for (Eigen::Index i = 0; i < m; ++i) {
      const Eigen::Index a = t.axes[i];
      AtDelta.noalias() += H_bm.row(a).transpose() * Delta.row(i);
      v_b[i] = v[a];
    }
    const Small JJt = J * J.transpose();
    const Small JAtDelta = J * AtDelta;
    const Small G = Eigen::PartialPivLU<Small>(JJt).solve(JAtDelta);
    const Small M = G.transpose() * U;
    bool conditioned;
    Small inverse;
    if (w == 1) {  // cond of a 1 x 1 matrix: 1, or infinite at 0
      conditioned = M(0, 0) != 0.0 && 1.0 < 1.0 / independence;
      if (conditioned) inverse = Small::Constant(1, 1, 1.0 / M(0, 0));
    } else {
      const Eigen::JacobiSVD<Small> svd(M);
      const SmallV sv = svd.singularValues();
      conditioned = sv[sv.size() - 1] > 0.0 && sv[0] / sv[sv.size() - 1] < 1.0 / independence;
      if (conditioned) inverse = M.inverse();
    }
    if (conditioned) {
      for (Eigen::Index i = 0; i < m; ++i)
        shift_b[i] = q[t.axes[i]] - t.base0[i];
      const SmallV damping = t.DeltaG * v_b;
      const SmallV shift = t.DeltaG * shift_b;
      SmallV amplitude(w);
      for (Eigen::Index i = 0; i < w; ++i)
        amplitude[i] = std::hypot(damping[i], t.omega[i] * shift[i]);
      const SmallV stroke = inverse.cwiseAbs() * amplitude.cwiseQuotient(t.omega.cwiseAbs2());
      const double largest = stroke.maxCoeff();
      const double limit = margin * bound;
      const double scale = largest <= limit ? 1.0 : limit / largest;
      const SmallV push = inverse * damping;
      for (Eigen::Index i = 0; i < w; ++i)  // for a base mode it fades as the stroke runs out
        accel[i] += scale * (fade > 0.0 ? std::clamp((bound - std::abs(disp[i])) / fade, 0.0,
                                                     1.0) * push[i] : push[i]);
    }
    for (Eigen::Index i = 0; i < w; ++i) {
      const double high = t.wall(0, i) * (bound - disp[i]) - t.wall(1, i) * speed[i];
      const double low = -t.wall(0, i) * (bound + disp[i]) - t.wall(1, i) * speed[i];
      accel[i] = std::min(std::max(accel[i], low), high);
    }
    r.reference = t.P * r.reference + U * accel;
  }

  StateKernel kernel_;
  bool predicted_;
  flexctrl::Hierarchy hierarchy_;
  std::vector<Task> tasks_;
  std::vector<std::vector<std::size_t>> levels_;
  int log_end_tip_ = -1, log_force_ = -1, det_b_ = -1;
  Mat log_S_;
  Vector log_point_;
  bool det_a_ = false, det_a_matrix_ = false, det_b_matrix_ = false, configured_ = false;
};

}  // namespace flexctrl
