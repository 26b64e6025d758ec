// Small geometry the closed forms (line and point laser) and the screen
// share: rotations, the RQ split of a camera matrix, a plane through points,
// and a cell's camera from a closed form's K. Eigen only (no Ceres).
#ifndef LASERCAL_SOLVER_GEOMETRY_HPP
#define LASERCAL_SOLVER_GEOMETRY_HPP

#include <Eigen/Dense>

#include <string>
#include <vector>

#include "lasercal/model.h"

namespace lc {

// printf into a std::string (messages; at most 511 characters).
std::string strf(const char *fmt, ...) __attribute__((format(printf, 1, 2)));

// The angle of A^T B, in degrees.
double rotation_angle_deg(const Eigen::Matrix3d &A, const Eigen::Matrix3d &B);

// The rotation nearest to S (Frobenius): the mean of rotations from their sum.
Eigen::Matrix3d nearest_rotation(const Eigen::Matrix3d &S);

// A = K R with K upper triangular, positive diagonal, K(2,2) = 1, and R a
// rotation; A must have det > 0.
void rq3(const Eigen::Matrix3d &A, Eigen::Matrix3d *K, Eigen::Matrix3d *R);

// The plane through pts (at least 3) by total least squares as its vector
// a = n d (n the unit normal, d the distance from the origin); the scatter
// matrix's eigenvalues, ascending, in *eig when given (a flat spread: the
// points on one line).
Eigen::Vector3d fit_plane(const std::vector<Eigen::Vector3d> &pts, Eigen::Vector3d *eig = nullptr);

// A closed form's camera into a cell: K (pixels, any scale), the image size,
// the radial terms c1, c2 it was solved with (about the image centre in
// pixels: scaled to the model's, about the principal point in normalised
// coordinates, the same to first order), and R_CB, t_BC (camera in base).
void set_camera(const Eigen::Matrix3d &K, int width, int height, double c1, double c2, const Eigen::Matrix3d &RCB,
		const Eigen::Vector3d &tBC, lc_cell *out);

}  // namespace lc

#endif
