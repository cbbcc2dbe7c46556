// flexctrl's C++ core (CMakeLists.txt builds it at install time as flexctrl._cpp): hot
// paths without their Python glue, each calling the same Pinocchio algorithms as the
// Python code does (the hierarchical solver is in hierarchy.cpp).
//
// Rk4Core: the Pinocchio plant's RK4 step, the same arithmetic as
// PinocchioPlant._rk4_vector in flexctrl/sim/plant.py around Pinocchio's ABA.
// State y = [q; v] (nq + nv), Euclidean configurations only (nq == nv).
// Generalized input of a stage: u = [f_ext; tau] + K q_rest - KD y, KD = [K | D].
//
// StateKernel: what flexctrl.state.RobotState reads from Pinocchio at one (q, v),
// packed into one vector (computeAllTerms, the end-tip frame's Jacobian, placement
// and classical acceleration, the centres of mass).

#if __has_include(<pinocchio/multibody.hpp>)
#include <pinocchio/multibody.hpp>
#else
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#endif
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/frames.hpp>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <boost/python.hpp>
#include <eigenpy/eigenpy.hpp>

#include <stdexcept>
#include <vector>

namespace bp = boost::python;
using pinocchio::Data;
using pinocchio::Model;
using Vector = Eigen::VectorXd;
using ConstRef = Eigen::Ref<const Vector>;
using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

class Rk4Core {
public:
  Rk4Core(const Model &model, const Matrix &KD, const Vector &Kq_rest)
      : model_(model), data_(model_), KD_(KD), Kq_rest_(Kq_rest), nq_(model.nq),
        nv_(model.nv), ua_(model.nv), um_(model.nv), ub_(model.nv), u_(model.nv),
        k1_(model.nq + model.nv), k2_(model.nq + model.nv), k3_(model.nq + model.nv),
        k4_(model.nq + model.nv), ys_(model.nq + model.nv) {
    if (model.nq != model.nv)
      throw std::invalid_argument("the C++ RK4 core needs Euclidean configurations (nq == nv)");
    if (KD.rows() != nv_ || KD.cols() != nq_ + nv_ || Kq_rest.size() != nv_)
      throw std::invalid_argument("KD must be nv x (nq + nv) and Kq_rest of size nv");
  }

  // One RK4 step of length h from y; forces (k,) at the step's start (from the right),
  // middle and end (from the left); torque (n,) held.
  Vector step(const ConstRef &y, double h, const ConstRef &fa, const ConstRef &fm,
              const ConstRef &fb, const ConstRef &tau) {
    check(y, fa, fm, fb, tau);
    input(ua_, fa, tau);
    input(um_, fm, tau);
    input(ub_, fb, tau);
    const double hh = 0.5 * h;
    derivative(y, ua_, k1_);
    ys_ = y + hh * k1_;
    derivative(ys_, um_, k2_);
    ys_ = y + hh * k2_;
    derivative(ys_, um_, k3_);
    ys_ = y + h * k3_;
    derivative(ys_, ub_, k4_);
    return y + (h / 6.0) * (k1_ + 2.0 * (k2_ + k3_) + k4_);
  }

  // v_dot at y under the base force f (k,) and torque tau (n,).
  Vector acceleration(const ConstRef &y, const ConstRef &f, const ConstRef &tau) {
    check(y, f, f, f, tau);
    input(ua_, f, tau);
    u_ = ua_ - KD_ * y;
    return pinocchio::aba(model_, data_, ConstRef(y.head(nq_)), ConstRef(y.tail(nv_)),
                          ConstRef(u_));
  }

private:
  void check(const ConstRef &y, const ConstRef &fa, const ConstRef &fm, const ConstRef &fb,
             const ConstRef &tau) const {
    const Eigen::Index k = nv_ - tau.size();
    if (y.size() != nq_ + nv_ || k < 0 || fa.size() != k || fm.size() != k || fb.size() != k)
      throw std::invalid_argument("wrong sizes: y (nq + nv), forces (k), tau (n = nv - k)");
  }

  void input(Vector &u, const ConstRef &f, const ConstRef &tau) const {
    const Eigen::Index k = f.size();
    u.head(k) = f;
    u.tail(nv_ - k) = tau;
    u += Kq_rest_;
  }

  void derivative(const ConstRef &y, const Vector &u_in, Vector &out) {
    u_ = u_in - KD_ * y;
    out.head(nq_) = y.tail(nv_);
    out.tail(nv_) = pinocchio::aba(model_, data_, ConstRef(y.head(nq_)),
                                   ConstRef(y.tail(nv_)), ConstRef(u_));
  }

  Model model_;
  Data data_;
  Matrix KD_;
  Vector Kq_rest_;
  Eigen::Index nq_, nv_;
  Vector ua_, um_, ub_, u_, k1_, k2_, k3_, k4_, ys_;
};

// RobotState's Pinocchio quantities in one call. Layout of the returned vector (row-major
// blocks): H (nv x nv, both triangles), c (nv), frame Jacobian LOCAL_WORLD_ALIGNED
// (6 x nv), frame translation (3), rotation (3 x 3), linear velocity J_lin v (3),
// classical acceleration linear (3)
// and angular (3), total centre of mass (3), its Jacobian (3 x nv), arm centre of mass
// (3): total mass times the total centre minus each base body's mass times its world
// centre, over the arm's mass (the order of RobotState._com_terms); then, for the given
// base acceleration a_b, the end-tip acceleration at zero arm acceleration
// J_dot q_dot + J_eb a_b (3) and the arm torque at zero arm acceleration of Eq. (12),
// H_bm^T a_b + D_m q_dot + c_m (n).
class StateKernel {
public:
  // k: the number of base coordinates (the base joints' velocity dimensions summed)
  StateKernel(const Model &model, std::size_t frame, const bp::list &base_joints,
              Eigen::Index k, double total_mass, double arm_mass, const Matrix &D_m,
              const Matrix &K_b, const Matrix &D_b, const Vector &base_rest)
      : model_(model), data_(model_), frame_(frame), total_mass_(total_mass),
        arm_mass_(arm_mass), D_m_(D_m), K_b_(K_b), D_b_(D_b), base_rest_(base_rest), k_(k),
        J6_(6, model.nv) {
    if (frame >= static_cast<std::size_t>(model_.nframes))
      throw std::invalid_argument("frame index out of range");
    for (bp::ssize_t i = 0; i < bp::len(base_joints); ++i) {
      const std::size_t j = bp::extract<std::size_t>(base_joints[i]);
      if (j == 0 || j >= static_cast<std::size_t>(model_.njoints))
        throw std::invalid_argument("base joint index out of range");
      base_.push_back(j);
    }
    if (k_ < 1 || k_ >= model_.nv)
      throw std::invalid_argument("k must count the base coordinates (1 <= k < nv)");
    if (D_m.rows() != model.nv - k_ || D_m.cols() != model.nv - k_)
      throw std::invalid_argument("D_m must be n x n (n = nv - k)");
    if (K_b.rows() != k_ || K_b.cols() != k_ || D_b.rows() != k_ || D_b.cols() != k_ ||
        base_rest.size() != k_)
      throw std::invalid_argument("K_b and D_b must be k x k and base_rest of size k");
    J6_.setZero();
  }

  static Eigen::Index size(Eigen::Index nv) {
    return nv * nv + nv + 6 * nv + 12 + 3 + 6 + 3 + 3 * nv + 3 + 3;  // + n (arm bias)
  }

  // a_b: the base acceleration (k,) the two bias terms at the end use.
  Vector compute(const ConstRef &q, const ConstRef &v, const ConstRef &a_b) {
    return compute_(q, v, a_b, false);
  }

  // The same with the predicted base acceleration (RobotState's "predicted"): the base
  // row of Eq. (1) without the external force, V_b_dot = a0 + G q_ddot,
  // a0 = -H_b^-1 (C_b + D_b V_b + K_b (q_b - q_b_rest)), G = -H_b^-1 H_bm (one Cholesky
  // solve for both, as the Python path's dposv; LU where H_b is not positive definite);
  // the bias terms use a0, and a0 (k), G (k x n, row-major), J_e + J_eb G (3 x n) and
  // H_m + H_bm^T G (n x n) follow them.
  Vector compute_predicted(const ConstRef &q, const ConstRef &v) {
    return compute_(q, v, Vector::Zero(k_), true);
  }

private:
  Vector compute_(const ConstRef &q, const ConstRef &v, const ConstRef &a_given, bool predict) {
    const Eigen::Index nv = model_.nv, k = k_, n = nv - k_;
    if (q.size() != model_.nq || v.size() != nv || a_given.size() != k)
      throw std::invalid_argument("wrong sizes: q (nq), v (nv), base acceleration (k)");
    pinocchio::computeAllTerms(model_, data_, q, v);
    data_.M.triangularView<Eigen::StrictlyLower>() =
        data_.M.transpose().triangularView<Eigen::StrictlyLower>();
    Vector a_b = a_given;
    Matrix G;
    if (predict) {
      Eigen::MatrixXd rhs(k, n + 1);
      rhs.col(0) = data_.nle.head(k) + D_b_ * v.head(k) + K_b_ * (q.head(k) - base_rest_);
      rhs.rightCols(n) = data_.M.topRightCorner(k, n);
      const Eigen::MatrixXd H_b = data_.M.topLeftCorner(k, k);
      Eigen::LLT<Eigen::MatrixXd> llt(H_b);
      const Eigen::MatrixXd sol = llt.info() == Eigen::Success ? Eigen::MatrixXd(llt.solve(rhs))
                                                               : Eigen::MatrixXd(H_b.partialPivLu().solve(rhs));
      a_b = -sol.col(0);
      G = -sol.rightCols(n);
    }
    Vector out(size(nv) + n + (predict ? k + k * n + 3 * n + n * n : 0));
    Eigen::Index o = 0;
    auto put = [&out, &o](const auto &block) {  // row-major, as numpy reads it
      Eigen::Map<Matrix>(out.data() + o, block.rows(), block.cols()) = block;
      o += block.rows() * block.cols();
    };
    put(data_.M);
    put(data_.nle);
    J6_.setZero();
    pinocchio::getFrameJacobian(model_, data_, frame_, pinocchio::LOCAL_WORLD_ALIGNED, J6_);
    put(J6_);
    const auto &placement = pinocchio::updateFramePlacement(model_, data_, frame_);
    put(placement.translation());
    put(placement.rotation());
    const auto drift = pinocchio::getFrameClassicalAcceleration(model_, data_, frame_,
                                                               pinocchio::LOCAL_WORLD_ALIGNED);
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  // J_lin v, summed in column order
    for (Eigen::Index j = 0; j < nv; ++j)
      velocity += J6_.col(j).head<3>() * v[j];
    put(velocity);
    put(drift.linear());
    put(drift.angular());
    put(data_.com[0]);
    put(data_.Jcom);
    Eigen::Vector3d moment = total_mass_ * data_.com[0];
    for (const std::size_t j : base_) {
      const auto &body = model_.inertias[j];
      moment -= body.mass() * data_.oMi[j].act(body.lever());
    }
    put(moment / arm_mass_);
    // end-tip acceleration at zero arm acceleration: J_dot q_dot + J_eb V_b_dot
    put(drift.linear() + J6_.topLeftCorner(3, k) * a_b);
    // arm torque at zero arm acceleration, Eq. (12): H_bm^T V_b_dot + D_m q_dot + c_m
    put(data_.M.topRightCorner(k, n).transpose() * a_b + D_m_ * v.tail(n) + data_.nle.tail(n));
    if (predict) {
      put(a_b);
      put(G);
      // what the tasks and Eq. (12) use of the prediction: the end-tip's generalized
      // Jacobian J_e + J_eb G (3 x n) and the arm's inertia under it, H_m + H_bm^T G
      // (n x n: Eq. (12) is then tau = (H_m + H_bm^T G) q_ddot + the arm bias at a0)
      put(J6_.block(0, k, 3, n) + J6_.topLeftCorner(3, k) * G);
      put(data_.M.bottomRightCorner(n, n) + data_.M.topRightCorner(k, n).transpose() * G);
    }
    return out;
  }

  Model model_;
  Data data_;
  std::size_t frame_;
  std::vector<std::size_t> base_;
  double total_mass_, arm_mass_;
  Matrix D_m_, K_b_, D_b_;
  Vector base_rest_;
  Eigen::Index k_;
  Eigen::Matrix<double, 6, Eigen::Dynamic> J6_;
};

void register_hierarchy();  // hierarchy.cpp

BOOST_PYTHON_MODULE(_cpp) {
  eigenpy::enableEigenPy();
  // the versions this module was compiled against (flexctrl/native.py checks them first)
  bp::scope().attr("PINOCCHIO_VERSION") = FLEXCTRL_PINOCCHIO_VERSION;
  bp::scope().attr("EIGENPY_VERSION") = FLEXCTRL_EIGENPY_VERSION;
  eigenpy::enableEigenPySpecific<Matrix>();
  bp::class_<Rk4Core, boost::noncopyable>(
      "Rk4Core", bp::init<const Model &, const Matrix &, const Vector &>(
                     bp::args("self", "model", "KD", "Kq_rest")))
      .def("step", &Rk4Core::step, bp::args("self", "y", "h", "fa", "fm", "fb", "tau"))
      .def("acceleration", &Rk4Core::acceleration, bp::args("self", "y", "f", "tau"));
  bp::class_<StateKernel, boost::noncopyable>(
      "StateKernel",
      bp::init<const Model &, std::size_t, const bp::list &, Eigen::Index, double, double,
               const Matrix &, const Matrix &, const Matrix &, const Vector &>(
          bp::args("self", "model", "frame", "base_joints", "k", "total_mass", "arm_mass",
                   "D_m", "K_b", "D_b", "base_rest")))
      .def("compute", &StateKernel::compute, bp::args("self", "q", "v", "a_b"))
      .def("compute_predicted", &StateKernel::compute_predicted, bp::args("self", "q", "v"));
  register_hierarchy();
}
