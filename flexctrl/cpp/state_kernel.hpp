// StateKernel: what flexctrl.model.state.RobotState reads from Pinocchio at one (q, v)
// (computeAllTerms, the end-tip frame's Jacobian, placement and classical acceleration,
// the centres of mass, the predicted base acceleration), for Python packed into one
// vector, and read in place by the fused VS step (stack.cpp).
#pragma once

#if __has_include(<pinocchio/multibody.hpp>)
#include <pinocchio/multibody.hpp>
#else
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#endif
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/frames.hpp>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <boost/python.hpp>

#include <stdexcept>
#include <vector>

namespace flexctrl {

namespace bp = boost::python;
using pinocchio::Data;
using pinocchio::Model;
using Vector = Eigen::VectorXd;
using ConstRef = Eigen::Ref<const Vector>;
using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// RobotState's Pinocchio quantities in one call. Layout of the packed vector (row-major
// blocks): H (nv x nv, both triangles), c (nv), frame Jacobian LOCAL_WORLD_ALIGNED
// (6 x nv), frame translation (3), rotation (3 x 3), linear velocity J_lin v (3),
// classical acceleration linear (3)
// and angular (3), total centre of mass (3), its Jacobian (3 x nv), arm centre of mass
// (3): total mass times the total centre minus each base body's mass times its world
// centre, over the arm's mass (the order of RobotState._com_terms); then, for the given
// base acceleration a_b, the end-tip acceleration at zero arm acceleration
// J_dot q_dot + J_eb a_b (3) and the arm torque at zero arm acceleration of Eq. (12),
// H_bm^T a_b + D_m q_dot + c_m (n).
//
// evaluate() computes these into the kernel's members (the fused VS step of stack.cpp
// reads them there); compute() and compute_predicted() also pack them for Python.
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
    evaluate(q, v, a_b, false);
    return pack();
  }

  // The same with the predicted base acceleration (RobotState's "predicted"): the base
  // row of Eq. (1) without the external force, V_b_dot = a0 + G q_ddot,
  // a0 = -H_b^-1 (C_b + D_b V_b + K_b (q_b - q_b_rest)), G = -H_b^-1 H_bm (one Cholesky
  // solve for both, as the Python path's dposv; LU where H_b is not positive definite);
  // the bias terms use a0, and a0 (k), G (k x n, row-major), J_e + J_eb G (3 x n) and
  // H_m + H_bm^T G (n x n) follow them.
  Vector compute_predicted(const ConstRef &q, const ConstRef &v) {
    evaluate(q, v, Vector::Zero(k_), true);
    return pack();
  }

  // Every quantity at (q, v): with predict, the predicted base acceleration a0 + G qdd
  // (a_given is then ignored), else a_given.
  void evaluate(const ConstRef &q, const ConstRef &v, const ConstRef &a_given, bool predict) {
    const Eigen::Index nv = model_.nv, k = k_, n = nv - k_;
    if (q.size() != model_.nq || v.size() != nv || a_given.size() != k)
      throw std::invalid_argument("wrong sizes: q (nq), v (nv), base acceleration (k)");
    pinocchio::computeAllTerms(model_, data_, q, v);
    data_.M.triangularView<Eigen::StrictlyLower>() =
        data_.M.transpose().triangularView<Eigen::StrictlyLower>();
    predicted_ = predict;
    if (predict) {
      Eigen::MatrixXd rhs(k, n + 1);
      rhs.col(0) = data_.nle.head(k) + D_b_ * v.head(k) + K_b_ * (q.head(k) - base_rest_);
      rhs.rightCols(n) = data_.M.topRightCorner(k, n);
      const Eigen::MatrixXd H_b = data_.M.topLeftCorner(k, k);
      Eigen::LLT<Eigen::MatrixXd> llt(H_b);
      const Eigen::MatrixXd sol = llt.info() == Eigen::Success ? Eigen::MatrixXd(llt.solve(rhs))
                                                               : Eigen::MatrixXd(H_b.partialPivLu().solve(rhs));
      a_b_ = -sol.col(0);
      G_ = -sol.rightCols(n);
    } else {
      a_b_ = a_given;
    }
    J6_.setZero();
    pinocchio::getFrameJacobian(model_, data_, frame_, pinocchio::LOCAL_WORLD_ALIGNED, J6_);
    placement_ = pinocchio::updateFramePlacement(model_, data_, frame_);
    const auto drift = pinocchio::getFrameClassicalAcceleration(model_, data_, frame_,
                                                               pinocchio::LOCAL_WORLD_ALIGNED);
    drift_ = drift.linear();
    angular_drift_ = drift.angular();
    velocity_.setZero();  // J_lin v, summed in column order
    for (Eigen::Index j = 0; j < nv; ++j)
      velocity_ += J6_.col(j).head<3>() * v[j];
    // end-tip acceleration at zero arm acceleration: J_dot q_dot + J_eb V_b_dot
    tip_bias_ = drift_ + J6_.topLeftCorner(3, k) * a_b_;
    // arm torque at zero arm acceleration, Eq. (12): H_bm^T V_b_dot + D_m q_dot + c_m
    arm_bias_ = data_.M.topRightCorner(k, n).transpose() * a_b_ + D_m_ * v.tail(n) +
                data_.nle.tail(n);
    if (predict) {
      // what the tasks and Eq. (12) use of the prediction: the end-tip's generalized
      // Jacobian J_e + J_eb G (3 x n) and the arm's inertia under it, H_m + H_bm^T G
      // (n x n: Eq. (12) is then tau = (H_m + H_bm^T G) q_ddot + the arm bias at a0)
      J_gen_ = J6_.block(0, k, 3, n) + J6_.topLeftCorner(3, k) * G_;
      H_gen_ = data_.M.bottomRightCorner(n, n) + data_.M.topRightCorner(k, n).transpose() * G_;
    }
  }

  // what evaluate() computed (the fused VS step reads these)
  Eigen::Index k() const { return k_; }
  Eigen::Index n() const { return model_.nv - k_; }
  const Model &model() const { return model_; }
  bool predicted() const { return predicted_; }
  const Eigen::MatrixXd &H() const { return data_.M; }
  const Eigen::VectorXd &c() const { return data_.nle; }
  const Eigen::Vector3d &position() const { return placement_.translation(); }
  const Eigen::Vector3d &velocity() const { return velocity_; }
  const Eigen::Vector3d &tip_bias() const { return tip_bias_; }
  const Vector &arm_bias() const { return arm_bias_; }
  // the end-tip's linear Jacobian over the arm's joints as the tasks see it: J_e + J_eb G
  // (predicted) or J_e (measured)
  Matrix end_tip_rows() const {
    return predicted_ ? J_gen_ : Matrix(J6_.block(0, k_, 3, model_.nv - k_));
  }
  // H_m + H_bm^T G (predicted) or H_m (measured): Eq. (12)'s inertia
  Matrix arm_inertia() const {
    return predicted_ ? H_gen_ : Matrix(data_.M.bottomRightCorner(n(), n()));
  }
  Matrix coupling() const { return data_.M.topRightCorner(k_, n()); }  // H_bm
  // H_bm in place (no copy), for the per-step arithmetic that reads a few rows of it
  auto coupling_block() const { return data_.M.topRightCorner(k_, n()); }

private:
  Vector pack() const {
    const Eigen::Index nv = model_.nv, k = k_, n = nv - k_;
    Vector out(size(nv) + n + (predicted_ ? k + k * n + 3 * n + n * n : 0));
    Eigen::Index o = 0;
    auto put = [&out, &o](const auto &block) {  // row-major, as numpy reads it
      Eigen::Map<Matrix>(out.data() + o, block.rows(), block.cols()) = block;
      o += block.rows() * block.cols();
    };
    put(data_.M);
    put(data_.nle);
    put(J6_);
    put(placement_.translation());
    put(placement_.rotation());
    put(velocity_);
    put(drift_);
    put(angular_drift_);
    put(data_.com[0]);
    put(data_.Jcom);
    Eigen::Vector3d moment = total_mass_ * data_.com[0];
    for (const std::size_t j : base_) {
      const auto &body = model_.inertias[j];
      moment -= body.mass() * data_.oMi[j].act(body.lever());
    }
    put(moment / arm_mass_);
    put(tip_bias_);
    put(arm_bias_);
    if (predicted_) {
      put(a_b_);
      put(G_);
      put(J_gen_);
      put(H_gen_);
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
  pinocchio::SE3 placement_;
  Eigen::Vector3d drift_, angular_drift_, velocity_, tip_bias_;
  Vector a_b_, arm_bias_;
  Matrix G_, J_gen_, H_gen_;
  bool predicted_ = false;
};

}  // namespace flexctrl
