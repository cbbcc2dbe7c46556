// Rk4Core: the Pinocchio plant's RK4 step, the same arithmetic as
// PinocchioPlant._rk4_vector in flexctrl/sim/plant.py around Pinocchio's ABA.
// State y = [q; v] (nq + nv), Euclidean configurations only (nq == nv).
// Generalized input of a stage: u = [f_ext; tau] + K q_rest - KD y, KD = [K | D].
// Registered in native.cpp; the closed loop of loop.cpp drives it without Python.
#pragma once

#include "state_kernel.hpp"

#include <pinocchio/algorithm/aba.hpp>

#include <stdexcept>

namespace flexctrl {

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

}  // namespace flexctrl
