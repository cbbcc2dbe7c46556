// Rk4Core: the Pinocchio plant's RK4 step, the same arithmetic as
// PinocchioPlant._rk4_vector (Euclidean configurations, nq == nv) and _rk4_lie (joints on
// a Lie group, such as continuous joints in (cos, sin): RK4 in local coordinates, each
// stage's configuration advanced along pinocchio::integrate) in flexctrl/sim/plant.py,
// around Pinocchio's ABA. State y = [q; v] (nq + nv); not for a free-flyer base (its
// spring and RKMK step stay in Python).
// Generalized input of a stage: u = [f_ext; tau] + K q_rest - KD y, KD = [K | D].
// Registered in native.cpp; the closed loop of loop.cpp drives it without Python.
#pragma once

#include "state_kernel.hpp"

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>

#include <stdexcept>

namespace flexctrl {

class Rk4Core {
public:
  Rk4Core(const Model &model, const Matrix &KD, const Vector &Kq_rest)
      : model_(model), data_(model_), KD_(KD), Kq_rest_(Kq_rest), nq_(model.nq),
        nv_(model.nv), ua_(model.nv), um_(model.nv), ub_(model.nv), u_(model.nv),
        k1_(2 * model.nv), k2_(2 * model.nv), k3_(2 * model.nv), k4_(2 * model.nv),
        ys_(model.nq + model.nv), lie_(model.nq != model.nv) {
    if (KD.rows() != nv_ || KD.cols() != nq_ + nv_ || Kq_rest.size() != nv_)
      throw std::invalid_argument("KD must be nv x (nq + nv) and Kq_rest of size nv");
  }

  Eigen::Index nq() const { return nq_; }
  Eigen::Index nv() const { return nv_; }

  // One RK4 step of length h from y; forces (k,) at the step's start (from the right),
  // middle and end (from the left); torque (n,) held.
  Vector step(const ConstRef &y, double h, const ConstRef &fa, const ConstRef &fm,
              const ConstRef &fb, const ConstRef &tau) {
    check(y, fa, fm, fb, tau);
    input(ua_, fa, tau);
    input(um_, fm, tau);
    input(ub_, fb, tau);
    const double hh = 0.5 * h;
    if (lie_) {  // _rk4_lie: advance(z, c, dz) = [integrate(q, c dz_q); v + c dz_v]
      derivative(y, ua_, k1_);
      advance(y, hh, k1_, ys_);
      derivative(ys_, um_, k2_);
      advance(y, hh, k2_, ys_);
      derivative(ys_, um_, k3_);
      advance(y, h, k3_, ys_);
      derivative(ys_, ub_, k4_);
      Vector next(nq_ + nv_);
      advance(y, h / 6.0, k1_ + 2.0 * (k2_ + k3_) + k4_, next);
      return next;
    }
    derivative(y, ua_, k1_);
    ys_ = y + hh * k1_;
    derivative(ys_, um_, k2_);
    ys_ = y + hh * k2_;
    derivative(ys_, um_, k3_);
    ys_ = y + h * k3_;
    derivative(ys_, ub_, k4_);
    return y + (h / 6.0) * (k1_ + 2.0 * (k2_ + k3_) + k4_);
  }

  // The same step followed by the acceleration v_dot (nv) at its end under the force
  // from the left fb and the held torque (what the simulator's accelerometer reads
  // there): [y' (nq + nv), v_dot (nv)], one call instead of two.
  Vector step_measured(const ConstRef &y, double h, const ConstRef &fa, const ConstRef &fm,
                       const ConstRef &fb, const ConstRef &tau) {
    const Vector next = step(y, h, fa, fm, fb, tau);
    Vector out(nq_ + 2 * nv_);
    out.head(nq_ + nv_) = next;
    u_ = ub_ - KD_ * next;
    out.tail(nv_) = pinocchio::aba(model_, data_, ConstRef(next.head(nq_)),
                                   ConstRef(next.tail(nv_)), ConstRef(u_));
    return out;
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

  // [v; v_dot] (2 nv): for Euclidean configurations the derivative of y itself
  void derivative(const ConstRef &y, const Vector &u_in, Vector &out) {
    u_ = u_in - KD_ * y;
    out.head(nv_) = y.tail(nv_);
    out.tail(nv_) = pinocchio::aba(model_, data_, ConstRef(y.head(nq_)),
                                   ConstRef(y.tail(nv_)), ConstRef(u_));
  }

  void advance(const ConstRef &y, double c, const Vector &dz, Vector &out) const {
    const Vector dq = c * dz.head(nv_);
    out.head(nq_) = pinocchio::integrate(model_, y.head(nq_), dq);
    out.tail(nv_) = y.tail(nv_) + c * dz.tail(nv_);
  }

  Model model_;
  Data data_;
  Matrix KD_;
  Vector Kq_rest_;
  Eigen::Index nq_, nv_;
  Vector ua_, um_, ub_, u_, k1_, k2_, k3_, k4_, ys_;
  bool lie_;
};

}  // namespace flexctrl
