// The hierarchical solve of flexctrl.solvers.HierarchicalSolver in C++ (see
// hierarchy.cpp for the Python-facing solver, stack.cpp for the fused VS step): each
// level solved in what the levels above leave free, by its method (exact,
// Singularity-Consistent or damped), its metric, its scale-free index and the fraction
// of it met - the same arithmetic as flexctrl/solvers/hierarchy.py (the reference),
// statement by statement. The SVDs are Eigen's (Jacobi) instead of LAPACK's dgesdd: the
// same singular values to round-off, and the results do not depend on the choice of
// singular vectors (a null-space basis B enters only through B B^T and through
// corrections expressed in it).
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <vector>

namespace flexctrl {


using Vector = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

enum Kind { EXACT = 0, SINGULARITY_CONSISTENT = 1, DAMPED = 2 };

struct Method {
  Kind kind;
  double param;  // rcond (exact), mu_min (SC), damping (damped)
  bool gives_up() const { return kind != EXACT; }
  bool weighted() const { return kind == DAMPED; }
};

struct Level {
  Mat A;
  Vector rhs;
  std::optional<Mat> metric;
  bool identity;
};

// Number of singular values (sorted, largest first) above rcond times the largest.
inline Eigen::Index rank_of(const Vector &s, double rcond) {
  if (s.size() == 0 || s[0] <= 0.0) return 0;
  const double cut = rcond * s[0];
  Eigen::Index rank = s.size();
  while (rank > 0 && s[rank - 1] <= cut) --rank;
  return rank;
}

struct Svd {
  Mat U;     // m x min(m, r): the corrections use only these columns of the full U
  Vector s;  // min(m, r), descending
  Mat Vt;    // r x r (the null space of M is its last rows)
};

inline Svd svd(const Mat &M) {
  Svd out;
  if (M.size() == 0) {
    out.U = Mat::Zero(M.rows(), 0);
    out.s = Vector(0);
    out.Vt = Mat::Identity(M.cols(), M.cols());
    return out;
  }
  Eigen::JacobiSVD<Mat> dec(M, Eigen::ComputeThinU | Eigen::ComputeFullV);
  out.U = dec.matrixU();
  out.s = dec.singularValues();
  out.Vt = dec.matrixV().transpose();
  return out;
}

// The level's residual weight (see hierarchy._metric): longest weighted row of unit length.
inline Mat metric_of(const Level &level) {
  const Mat &A = level.A;
  if (!level.metric) {
    Vector norms = A.rowwise().squaredNorm().cwiseSqrt();
    for (Eigen::Index i = 0; i < norms.size(); ++i)
      if (norms[i] == 0.0) norms[i] = 1.0;
    return norms.cwiseInverse().asDiagonal();
  }
  const Mat &L = *level.metric;
  const Mat LA = L * A;
  const double longest = std::sqrt(LA.rowwise().squaredNorm().maxCoeff());
  return longest > 0.0 ? Mat(L * (1.0 / longest)) : L;
}

inline double gram_determinant(const Mat &A) {
  const Mat G = A * A.transpose();
  if (G.rows() == 1) return G(0, 0);
  if (G.rows() == 2) return G(0, 0) * G(1, 1) - G(0, 1) * G(1, 0);
  return G.determinant();
}

// mu = prod(s_M[:m]) / sqrt(det(A A^T)), clipped to 1 (see hierarchy._index)
inline double index_of(const Vector &s_M, const Mat &A) {
  const Eigen::Index m = A.rows();
  if (s_M.size() < m) return 0.0;
  Eigen::LLT<Mat> chol(A * A.transpose());
  double root;
  if (chol.info() != Eigen::Success) {
    const double gram = gram_determinant(A);
    if (gram <= 0.0) return 0.0;
    root = std::sqrt(gram);
  } else {
    root = chol.matrixLLT().diagonal().prod();
  }
  if (root <= 0.0) return 0.0;
  return std::min(1.0, s_M.head(m).prod() / root);
}

inline double fraction_met(const Mat &M, const Vector &e, const Vector &dy) {
  const double size = std::sqrt(e.dot(e));
  if (size == 0.0) return 1.0;
  const Vector r = M * dy - e;
  return std::min(1.0, std::max(0.0, 1.0 - std::sqrt(r.dot(r)) / size));
}

// The fraction of a level applied (see each method's scale()).
inline double scale_of(const Method &method, const Vector &s, Eigen::Index m, Eigen::Index r,
                double mu) {
  switch (method.kind) {
    case EXACT:
      return 1.0;
    case SINGULARITY_CONSISTENT:
      return std::min(1.0, std::pow(mu / method.param, 2));
    case DAMPED: {
      const double lam2 = method.param * method.param;
      if (lam2 == 0.0) return 1.0;
      const double smin = (s.size() && m <= r) ? s[s.size() - 1] : 0.0;
      return smin * smin / (smin * smin + lam2);
    }
  }
  return 1.0;
}

// The level's correction dy from the SVD of its (weighted) projected rows and residual e.
inline Vector correction(const Method &method, const Svd &d, const Vector &e, double mu) {
  const Eigen::Index m = d.U.rows(), r = d.Vt.rows();
  switch (method.kind) {
    case EXACT: {
      const Eigen::Index k = rank_of(d.s, method.param);
      const Vector w = (d.U.leftCols(k).transpose() * e).cwiseQuotient(d.s.head(k));
      return d.Vt.topRows(k).transpose() * w;
    }
    case SINGULARITY_CONSISTENT: {
      if (m > r)
        throw std::invalid_argument("a Singularity-Consistent level has more rows than "
                                    "coordinates left to it");
      const double scale = std::min(1.0, std::pow(mu / method.param, 2));
      if (scale == 0.0) return Vector::Zero(r);
      const Vector w = (d.U.transpose() * e).cwiseQuotient(d.s);
      return scale * (d.Vt.topRows(m).transpose() * w);
    }
    case DAMPED: {
      const double lam2 = method.param * method.param;
      const Eigen::Index k = d.s.size();
      Vector gain(k);
      for (Eigen::Index i = 0; i < k; ++i) {
        const double si = d.s[i];
        gain[i] = lam2 != 0.0 ? si / (si * si + lam2) : (si > 0.0 ? 1.0 / si : 0.0);
      }
      const Vector w = gain.cwiseProduct(d.U.leftCols(k).transpose() * e);
      return d.Vt.topRows(k).transpose() * w;
    }
  }
  return Vector::Zero(r);
}


// The levels' methods and the rank cut-off; solve() gives [qdd (n), measures (L),
// scales (L), beta, clamped].
class Hierarchy {
public:
  Hierarchy(std::vector<Method> methods, double rcond)
      : methods_(std::move(methods)), rcond_(rcond) {
    if (methods_.empty()) throw std::invalid_argument("at least one level");
  }

  std::size_t size() const { return methods_.size(); }

  Vector solve(const std::vector<Level> &levels) const {
    const std::size_t L = levels.size();
    if (L != methods_.size()) throw std::invalid_argument("one task level per solver level");
    const Eigen::Index n = levels[0].A.cols();
    for (const Level &level : levels)
      if (level.A.cols() != n) throw std::invalid_argument("task levels of different widths");
    std::vector<double> measures, scales;
    const Vector qdd = solve_from(0, levels, Vector::Zero(n), nullptr, &measures, &scales);
    const Eigen::Index nL = static_cast<Eigen::Index>(L);
    Vector out(n + 2 * nL + 2);
    out.head(n) = qdd;
    double beta = kNaN, clamped = 0.0;
    bool first = true;
    for (std::size_t j = 0; j < L; ++j) {
      double scale = scales[j];
      if (std::isnan(scale))  // met as far as the final qdd meets it
        scale = fraction_met(levels[j].A, levels[j].rhs, qdd);
      out[n + j] = measures[j];
      out[n + nL + j] = scale;
      if (methods_[j].kind == SINGULARITY_CONSISTENT) {
        const double sc = std::pow(measures[j] / methods_[j].param, 2);
        if (first) beta = std::min(1.0, sc);
        first = false;
        if (sc < 1.0) clamped = 1.0;
      }
    }
    out[n + 2 * nL] = beta;
    out[n + 2 * nL + 1] = clamped;
    return out;
  }

private:
  // Levels i.. given the solution so far and the basis B (n x r) of what the levels above
  // leave free (nullptr: everything); measures/scales recorded where given (NaN scale:
  // computed from the final qdd).
  Vector solve_from(std::size_t i, const std::vector<Level> &levels, Vector qdd,
                    const Mat *B_in, std::vector<double> *measures,
                    std::vector<double> *scales) const {
    const std::size_t last = levels.size() - 1;
    std::optional<Mat> B;
    if (B_in) B = *B_in;
    for (std::size_t j = i; j < levels.size(); ++j) {
      const Level &task = levels[j];
      const Method &method = methods_[j];
      if (B && B->cols() == 0) {
        if (measures) {
          measures->push_back(0.0);
          scales->push_back(kNaN);
        }
        continue;
      }
      const Mat &A = task.A;
      const Vector e = task.rhs - A * qdd;
      if (j == last && B && !method.gives_up() && task.identity) {
        qdd += *B * (B->transpose() * e);
        if (measures) {
          measures->push_back(1.0);
          scales->push_back(1.0);
        }
        continue;
      }
      const Mat M = B ? Mat(A * *B) : A;
      std::optional<Mat> W;
      if (method.weighted()) W = metric_of(task);
      const Mat M_w = W ? Mat(*W * M) : M;
      const Svd d = svd(M_w);
      const Vector e_w = W ? Vector(*W * e) : e;
      const double mu = !B ? 1.0 : index_of(d.s, W ? Mat(*W * A) : A);
      const double scale = scale_of(method, d.s, M.rows(), M.cols(), mu);
      Vector dy;
      if (method.gives_up() && scale < 1.0 && j < last) {
        // taken about what the levels below would do without this level
        const Vector low = solve_from(j + 1, levels, qdd, B ? &*B : nullptr, nullptr,
                                      nullptr) - qdd;
        const Vector y_low = B ? Vector(B->transpose() * low) : low;
        dy = correction(method, d, e_w - M_w * y_low, mu) + y_low;
      } else {
        dy = correction(method, d, e_w, mu);
      }
      if (B)
        qdd += *B * dy;
      else
        qdd += dy;
      const Eigen::Index rank = rank_of(d.s, rcond_);
      if (measures) {
        measures->push_back(mu);
        const bool exact = !method.gives_up() && rank == M.rows() && M.rows() <= M.cols();
        scales->push_back(exact ? 1.0 : fraction_met(M_w, e_w, dy));
      }
      if (j < last) {
        const Mat N = d.Vt.bottomRows(d.Vt.rows() - rank).transpose();  // ker M
        B = B ? Mat(*B * N) : N;
      }
    }
    return qdd;
  }

  std::vector<Method> methods_;
  double rcond_;
};

}  // namespace flexctrl
