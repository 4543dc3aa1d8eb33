#pragma once

// The Kalman update shared by both stages: fixed sizes, no heap, Joseph form (keeps P symmetric
// and positive semi-definite whatever the gain's rounding).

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
double normalisedInnovation(const Eigen::Matrix<double, N, N>& P,
                            const Eigen::Matrix<double, M, N>& H,
                            const Eigen::Matrix<double, M, M>& R,
                            const Eigen::Matrix<double, M, 1>& z) {
    const Eigen::Matrix<double, M, M> S = H * P * H.transpose() + R;
    const Eigen::LLT<Eigen::Matrix<double, M, M>> llt(S);
    if (llt.info() != Eigen::Success) return -1.0;
    return z.dot(llt.solve(z));
}

/// P <- (I - K H) P (I - K H)^T + K R K^T, returns dx = K z.
template <int N, int M>
KalmanInnovation<N, M> kalmanUpdate(Eigen::Matrix<double, N, N>& P,
                                    const Eigen::Matrix<double, M, N>& H,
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
    const Eigen::Matrix<double, N, N> IKH = Eigen::Matrix<double, N, N>::Identity() - K * H;
    P = IKH * P * IKH.transpose() + K * R * K.transpose();
    P = 0.5 * (P + P.transpose()).eval();
    out.ok = true;
    return out;
}

/// The covariance reset after folding the attitude error phi (rows/cols [i0, i0+3)) into q:
/// for the left (n-frame) error, exp(phi) = exp(phi+) exp(dphi) gives
/// phi+ = phi - dphi + 1/2 dphi x phi to first order, so G = I + 1/2 [dphi x] (Sola 2017, 7.2).
template <int N>
void resetAttitudeCovariance(Eigen::Matrix<double, N, N>& P, int i0, const Eigen::Vector3d& dphi) {
    Eigen::Matrix<double, N, N> G = Eigen::Matrix<double, N, N>::Identity();
    Eigen::Matrix3d s;
    s << 0.0, -dphi.z(), dphi.y(), dphi.z(), 0.0, -dphi.x(), -dphi.y(), dphi.x(), 0.0;
    G.template block<3, 3>(i0, i0) += 0.5 * s;
    P = G * P * G.transpose();
}

}  // namespace maghead::estimation
