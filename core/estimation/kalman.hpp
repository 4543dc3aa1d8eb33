#pragma once

// The Kalman update shared by both stages: fixed sizes, no heap. P <- P - K S K^T, written as
// P - K (P H^T)^T and symmetrised: O(N^2 M) instead of the Joseph form's O(N^3), which cost
// most of the time per sample; in double precision and with P re-symmetrised it stays PSD for
// these small, well-conditioned filters (the tests watch the filters' consistency).

#include <Eigen/Cholesky>
#include <Eigen/Core>

namespace maghead::estimation {

template <int N, int M>
struct KalmanInnovation {
    Eigen::Matrix<double, N, 1> dx;  ///< state correction
    double nis = 0.0;                ///< normalised innovation squared z^T S^-1 z (chi2, M dof)
    bool ok = false;                 ///< false when S is not positive definite (no update done)
};

/// Innovation test without an update: the NIS of z under H, R and P (a gate looks at it first).
template <int N, int M>
double normalisedInnovation(const Eigen::Matrix<double, N, N>& P, const Eigen::Matrix<double, M, N>& H,
                            const Eigen::Matrix<double, M, M>& R, const Eigen::Matrix<double, M, 1>& z) {
    const Eigen::Matrix<double, M, M> S = H * P * H.transpose() + R;
    const Eigen::LLT<Eigen::Matrix<double, M, M>> llt(S);
    if (llt.info() != Eigen::Success) return -1.0;
    return z.dot(llt.solve(z));
}

/// P <- P - K S K^T, returns dx = K z.
template <int N, int M>
KalmanInnovation<N, M> kalmanUpdate(Eigen::Matrix<double, N, N>& P, const Eigen::Matrix<double, M, N>& H,
                                    const Eigen::Matrix<double, M, M>& R,
                                    const Eigen::Matrix<double, M, 1>& z) {
    KalmanInnovation<N, M> out;
    const Eigen::Matrix<double, N, M> PHt = P * H.transpose();
    const Eigen::Matrix<double, M, M> S = H * PHt + R;
    const Eigen::LLT<Eigen::Matrix<double, M, M>> llt(S);
    if (llt.info() != Eigen::Success) {
        out.dx.setZero();
        return out;
    }
    const Eigen::Matrix<double, N, M> K = llt.solve(PHt.transpose()).transpose();
    out.dx = K * z;
    out.nis = z.dot(llt.solve(z));
    P.noalias() -= K * PHt.transpose();
    P = 0.5 * (P + P.transpose()).eval();
    out.ok = true;
    return out;
}

/// The covariance reset after folding the attitude error phi (rows/cols [i0, i0+3)) into q:
/// for the left (n-frame) error, exp(phi) = exp(phi+) exp(dphi) gives
/// phi+ = phi - dphi + 1/2 dphi x phi to first order, so G = I + 1/2 [dphi x] (Sola 2017, 7.2).
template <int N>
void resetAttitudeCovariance(Eigen::Matrix<double, N, N>& P, int i0, const Eigen::Vector3d& dphi) {
    // G differs from I only in the attitude block: transform those rows, then those columns.
    Eigen::Matrix3d g = Eigen::Matrix3d::Identity();
    g(0, 1) = -0.5 * dphi.z();
    g(0, 2) = 0.5 * dphi.y();
    g(1, 0) = 0.5 * dphi.z();
    g(1, 2) = -0.5 * dphi.x();
    g(2, 0) = -0.5 * dphi.y();
    g(2, 1) = 0.5 * dphi.x();
    const Eigen::Matrix<double, 3, N> rows = g * P.template middleRows<3>(i0);
    P.template middleRows<3>(i0) = rows;
    const Eigen::Matrix<double, N, 3> cols = P.template middleCols<3>(i0) * g.transpose();
    P.template middleCols<3>(i0) = cols;
}

}  // namespace maghead::estimation
