#pragma once

// The Kalman update shared by the filters: fixed sizes, no heap.
//
// Cost per sample is what matters here (a 3-row update runs on every sample), so:
// - an observation names the columns its H touches (H = [0 .. H_block .. 0]; most of ours see
//   3 or 6 of 6 to 15 states) and the products skip the zeros;
// - S (M <= 3 rows) is inverted in closed form after a positive-definiteness test (Sylvester's
//   criterion), where Eigen's LLT solve goes through its general triangular solver;
// - products are coefficient-based (lazyProduct): at these sizes Eigen's blocked GEMM path
//   costs more in packing than it saves;
// - P <- P - K S K^T is computed as P - K (P H^T)^T, O(N^2 M) instead of the Joseph form's
//   O(N^3), and the lower triangle then copied from the upper so that P stays exactly
//   symmetric (computing only one triangle was measured slower). In double precision it stays
//   PSD for these small, well-conditioned filters (the tests watch the filters' consistency).
// - the innovation (S^-1, NIS) is computed once and shared by the gate and the update.

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "common/rotation.hpp"  // skew

namespace maghead::estimation {

/// S^-1 of a symmetric M x M matrix, false unless S is positive definite. Closed form for
/// M <= 3 (only the upper triangle of S is read), LLT beyond.
template <int M>
bool invertSymmetricPositive(const Eigen::Matrix<double, M, M>& S, Eigen::Matrix<double, M, M>& S_inv) {
    if constexpr (M == 1) {
        if (!(S(0, 0) > 0.0)) return false;
        S_inv(0, 0) = 1.0 / S(0, 0);
        return true;
    } else if constexpr (M == 2) {
        const double det = S(0, 0) * S(1, 1) - S(0, 1) * S(0, 1);
        if (!(S(0, 0) > 0.0) || !(det > 0.0)) return false;
        const double inv_det = 1.0 / det;
        S_inv(0, 0) = S(1, 1) * inv_det;
        S_inv(1, 1) = S(0, 0) * inv_det;
        S_inv(0, 1) = -S(0, 1) * inv_det;
        S_inv(1, 0) = S_inv(0, 1);
        return true;
    } else if constexpr (M == 3) {
        const double a = S(0, 0), b = S(0, 1), c = S(0, 2), d = S(1, 1), e = S(1, 2), f = S(2, 2);
        const double c00 = d * f - e * e;  // cofactors of the symmetric matrix
        const double c01 = c * e - b * f;
        const double c02 = b * e - c * d;
        const double det = a * c00 + b * c01 + c * c02;
        if (!(a > 0.0) || !(a * d - b * b > 0.0) || !(det > 0.0)) return false;
        const double inv_det = 1.0 / det;
        S_inv(0, 0) = c00 * inv_det;
        S_inv(0, 1) = S_inv(1, 0) = c01 * inv_det;
        S_inv(0, 2) = S_inv(2, 0) = c02 * inv_det;
        S_inv(1, 1) = (a * f - c * c) * inv_det;
        S_inv(1, 2) = S_inv(2, 1) = (b * c - a * e) * inv_det;
        S_inv(2, 2) = (a * d - b * b) * inv_det;
        return true;
    } else {
        const Eigen::LLT<Eigen::Matrix<double, M, M>> llt(S);
        if (llt.info() != Eigen::Success) return false;
        S_inv = llt.solve(Eigen::Matrix<double, M, M>::Identity());
        return true;
    }
}

/// What an observation z = H x + v (v ~ N(0, R)) says against the prior P, before any update:
/// the gate reads nis, the update reuses PHt and S^-1.
template <int N, int M>
struct KalmanInnovation {
    Eigen::Matrix<double, N, M> PHt;    ///< P H^T
    Eigen::Matrix<double, M, M> S;      ///< H P H^T + R
    Eigen::Matrix<double, M, M> S_inv;  ///< S^-1
    Eigen::Matrix<double, M, 1> z;      ///< the innovation
    double nis = -1.0;                  ///< z^T S^-1 z (chi2, M dof); -1 when S is not positive definite
    bool ok = false;                    ///< false when S is not positive definite (do not update)
};

/// The innovation from P H^T and H P H^T, for callers whose H makes these a sum of blocks.
template <int N, int M>
KalmanInnovation<N, M> innovationOf(const Eigen::Matrix<double, N, M>& PHt,
                                    const Eigen::Matrix<double, M, M>& HPHt,
                                    const Eigen::Matrix<double, M, M>& R,
                                    const Eigen::Matrix<double, M, 1>& z) {
    KalmanInnovation<N, M> out;
    out.PHt = PHt;
    out.S = HPHt + R;
    out.z = z;
    out.ok = invertSymmetricPositive<M>(out.S, out.S_inv);
    if (out.ok) out.nis = z.dot(out.S_inv * z);
    return out;
}

/// The innovation of z under H = [0 .. H_block .. 0], H_block on the states [first, first + K).
template <int N, int M, int K>
KalmanInnovation<N, M> innovation(const Eigen::Matrix<double, N, N>& P, int first,
                                  const Eigen::Matrix<double, M, K>& H_block,
                                  const Eigen::Matrix<double, M, M>& R,
                                  const Eigen::Matrix<double, M, 1>& z) {
    Eigen::Matrix<double, N, M> PHt;
    PHt.noalias() = P.template middleCols<K>(first).lazyProduct(H_block.transpose());
    Eigen::Matrix<double, M, M> HPHt;
    HPHt.noalias() = H_block.lazyProduct(PHt.template middleRows<K>(first));
    return innovationOf<N, M>(PHt, HPHt, R, z);
}

/// The update of an innovation that passed its gate: P <- P - K (P H^T)^T with K = P H^T S^-1,
/// returns dx = K z. Does nothing (returns zero) when the innovation is not ok.
template <int N, int M>
Eigen::Matrix<double, N, 1> kalmanApply(Eigen::Matrix<double, N, N>& P, const KalmanInnovation<N, M>& in) {
    if (!in.ok) return Eigen::Matrix<double, N, 1>::Zero();
    Eigen::Matrix<double, N, M> K;
    K.noalias() = in.PHt.lazyProduct(in.S_inv);
    P.noalias() -= K.lazyProduct(in.PHt.transpose());
    // K (P H^T)^T is symmetric in exact arithmetic: keep P exactly so (lower from upper).
    for (int j = 0; j < N; ++j) {
        for (int i = j + 1; i < N; ++i) P(i, j) = P(j, i);
    }
    return K * in.z;
}

/// The covariance reset after folding the attitude error phi (rows/cols [i0, i0+3)) into q:
/// for the left (n-frame) error, exp(phi) = exp(phi+) exp(dphi) gives
/// phi+ = phi - dphi + 1/2 dphi x phi to first order, so G = I + 1/2 [dphi x] (Sola 2017, 7.2).
template <int N>
void resetAttitudeCovariance(Eigen::Matrix<double, N, N>& P, int i0, const Eigen::Vector3d& dphi) {
    // P <- G P G^T with G = I except on the attitude block, where G x = x + 1/2 dphi x x:
    // the attitude rows against each other state are turned by G (and mirrored), the
    // attitude block becomes G P_aa G^T.
    const Eigen::Vector3d half = 0.5 * dphi;
    for (int j = 0; j < N; ++j) {
        if (j >= i0 && j < i0 + 3) continue;
        Eigen::Vector3d column = P.col(j).template segment<3>(i0);
        column += half.cross(column);
        P.col(j).template segment<3>(i0) = column;
        P.row(j).template segment<3>(i0) = column.transpose();
    }
    const Eigen::Matrix3d g = Eigen::Matrix3d::Identity() + skew(half);
    const Eigen::Matrix3d attitude = P.template block<3, 3>(i0, i0);
    P.template block<3, 3>(i0, i0) = g * attitude * g.transpose();
}

/// Observations of one quantity gathered over a short interval and used as one update (the
/// filters' cost is their updates; the state error moves little meanwhile): n observations z_i
/// with variances r_i (isotropic) say what their mean says with R = sum(r_i) / n^2, which is
/// r / n for equal r. `time` is the caller's clock since the batch was last used. spread()
/// is the observations' own scatter about their mean, for a caller whose R comes from the data.
template <int M>
struct ObservationBatch {
    using Vector = Eigen::Matrix<double, M, 1>;
    Vector sum = Vector::Zero();
    double squared_sum = 0.0;  ///< sum of |z_i|^2
    double variance_sum = 0.0;
    int count = 0;
    double time = 0.0;  ///< s

    void add(const Vector& z, double variance) {
        sum += z;
        squared_sum += z.squaredNorm();
        variance_sum += variance;
        ++count;
    }
    bool empty() const { return count == 0; }
    Vector mean() const { return sum * (1.0 / static_cast<double>(count)); }
    double meanVariance() const {
        const double inv_n = 1.0 / static_cast<double>(count);
        return variance_sum * inv_n * inv_n;
    }
    /// The sample variance of the z_i about their mean, per component (averaged over the M).
    double spread() const {
        if (count == 0) return 0.0;
        const double inv_n = 1.0 / static_cast<double>(count);
        const double scatter = squared_sum * inv_n - (sum * inv_n).squaredNorm();
        return scatter > 0.0 ? scatter / M : 0.0;
    }
    /// The state error the residuals saw was corrected by an update in between: each residual
    /// z = H x loses H dx (first order), so that correction is not counted twice. A common
    /// shift leaves the spread as it was.
    void correct(const Vector& h_dx) {
        if (count == 0) return;
        const double n = static_cast<double>(count);
        squared_sum += n * h_dx.squaredNorm() - 2.0 * h_dx.dot(sum);
        sum -= n * h_dx;
    }
    void clear() { *this = ObservationBatch{}; }
};

}  // namespace maghead::estimation
