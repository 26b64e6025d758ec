/* The cell model of the paper (Section II): camera with the inverse Brown
 * distortion, camera pose in the base, laser plane on the hand, working planes.
 * Lengths in mm; angles in degrees at interfaces. Shared by the solver, the
 * synthetic data generator, the renderer and the simulated camera. */
#ifndef LASERCAL_MODEL_H
#define LASERCAL_MODEL_H

#ifdef __cplusplus
extern "C" {
#endif

#define LC_MAX_PLANES 16

/* The laser on the hand (lc_cell.laser): the paper's line laser (a plane) or
 * a single-point laser (a ray, the method of the paper's refs. [30], [31]). */
enum { LC_LASER_LINE = 0, LC_LASER_POINT = 1 };
/* The lens model of a camera (solver.camera_model, result camera.model). */
typedef enum lc_camera_model {
	LC_CAMERA_PAPER = 0,  /* the paper's eq. (1): k1 k2 p1 p2 map distorted to undistorted */
	LC_CAMERA_OPENCV = 1  /* OpenCV's / ROS's plumb_bob (Brown-Conrady): k1 k2 p1 p2 k3 map
			       * undistorted to distorted; skew is 0, as OpenCV has it */
} lc_camera_model;

typedef struct lc_camera {
	int width, height;          /* image size, px */
	double fu, fv, skew, u0, v0; /* K = [[fu, skew*fu, u0],[0, fv, v0],[0,0,1]] */
	double k1, k2, p1, p2;       /* paper: eq. (1), distorted to undistorted; opencv: forward */
	int model;                   /* lc_camera_model; 0 (zeroed struct) = the paper's */
	double k3;                   /* opencv only: the r^6 radial term (0 for the paper's) */
} lc_camera;

/* A rigid transform p_parent = R p_child + t (R row-major). */
typedef struct lc_rigid {
	double R[9];
	double t[3];
} lc_rigid;

typedef struct lc_cell {
	lc_camera camera;
	lc_rigid camera_in_base;         /* p_B = R_BC p_C + t_BC */
	double laser_a[3];               /* laser plane in the hand frame, a = (n.T) n */
	int n_planes;
	double plane_a[LC_MAX_PLANES][3]; /* working planes in the base frame */
	/* LC_LASER_LINE: laser_a above; LC_LASER_POINT: the ray below (laser_a unused) */
	int laser;
	double laser_point[3];           /* the ray's point nearest the flange origin, hand frame, mm */
	double laser_dir[3];             /* its unit emission direction, hand frame */
} lc_cell;

/* Where a working plane's surface ends (config cell.working_planes[i].extent):
 * an axis-aligned box in the base frame, mm; set 0 = unbounded. A stripe
 * beyond it is on something else (the table, the floor). */
typedef struct lc_plane_extent {
	int set;
	double min[3], max[3];
} lc_plane_extent;

/* --- rotations --- */
/* R = Rz(zyx[0]) Ry(zyx[1]) Rx(zyx[2]), degrees (the paper's theta, phi, varphi). */
void lc_rot_from_zyx_deg(const double zyx[3], double R[9]);
void lc_rot_to_zyx_deg(const double R[9], double zyx[3]);
/* Rotation of angle_deg about a (not necessarily unit) axis. */
void lc_rot_axis_angle_deg(const double axis[3], double angle_deg, double R[9]);
/* C = A B for row-major 3x3. */
void lc_mat3_mul(const double A[9], const double B[9], double C[9]);
/* y = A x, y = A^T x */
void lc_mat3_apply(const double A[9], const double x[3], double y[3]);
void lc_mat3_apply_t(const double A[9], const double x[3], double y[3]);
/* max |R R^T - I| entry: 0 for a rotation. */
double lc_rot_orthonormality_error(const double R[9]);

/* --- vectors --- */
double lc_vec3_dot(const double a[3], const double b[3]);
/* c = a x b (c may be a or b) */
void lc_vec3_cross(const double a[3], const double b[3], double c[3]);
double lc_vec3_norm(const double a[3]);
/* a / |a| in place; -1 (a unchanged) when |a| <= 1e-12. */
int lc_vec3_normalize(double a[3]);

/* --- planes --- */
/* a = d n with |n| = 1, d = |a| > 0; returns -1 if |a| is 0. */
int lc_plane_from_a(const double a[3], double n[3], double *d);

/* --- camera --- */
/* "paper" / "opencv"; NULL for an unknown model. */
const char *lc_camera_model_name(int model);
/* The model named name, or -1. */
int lc_camera_model_from_name(const char *name);
/* Pixel (distorted) to the undistorted point on the unit-z plane: eqs. (2) then
 * (1) for the paper's model; K^-1 then the inverse of OpenCV's forward model
 * (Newton iterations, src/cell/camera_opencv.c) for the opencv model. */
void lc_camera_undistort(const lc_camera *cam, double u, double v, double xu[2]);
/* Inverse of lc_camera_undistort (Newton iterations for the paper's model, in
 * closed form for the opencv model); 0, or -1 when it does not converge or the
 * point lies beyond the model's radial fold (far outside its valid region). */
int lc_camera_distort(const lc_camera *cam, const double xu[2], double uv[2]);
/* The opencv model's pieces (src/cell/camera_opencv.c), whatever c->model:
 * OpenCV's plumb_bob forward map on the unit-z plane (x_u -> x_d; k1 k2 p1 p2
 * k3, skew ignored as OpenCV ignores it), its pixel, and its inverse (pixel ->
 * x_u, Newton from x_d; the last iterate when it does not converge). */
void lc_camera_opencv_forward(const lc_camera *c, const double xu[2], double xd[2]);
int lc_camera_opencv_distort(const lc_camera *c, const double xu[2], double uv[2]);
void lc_camera_opencv_undistort(const lc_camera *c, double u, double v, double xu[2]);
/* Base-frame point to pixel; -1 when the point is behind the camera or the
 * distortion cannot be inverted. */
int lc_project_base_point(const lc_cell *cell, const double pB[3], double uv[2]);

/* --- stripes --- */
/* The laser plane of hand pose (R, t) in the base frame: n . x = d. */
void lc_laser_plane_base(const lc_cell *cell, const double hand_R[9], const double hand_t[3],
			 double n[3], double *d);
/* The 3D line where the laser plane of hand pose (R, t) meets working plane
 * `plane`: x = point + s dir, |dir| = 1, point closest to the base origin.
 * -1 when the planes are parallel. */
int lc_stripe_line_base(const lc_cell *cell, int plane, const double hand_R[9],
			const double hand_t[3], double point[3], double dir[3]);

/* --- the stripe in view (src/cell/view.c) --- */
/* How far inside the image border a stripe counts as in view, px: the
 * planner's criterion and where the simulation's stripe points end. */
#define LC_VIEW_MARGIN_PX 3.0
/* The part of the stripe of hand pose (R, t) on plane `plane` that projects
 * inside the image, margin_px from the border: x = point + s dir for s in
 * s_range (point, dir as lc_stripe_line_base); chord_px (may be NULL) is the
 * image distance between its ends. The longest visible piece when the curve
 * leaves and re-enters the view. LC_EINVAL for a plane not in the cell,
 * LC_EDEGENERATE when no part is visible. */
int lc_stripe_visible_segment(const lc_cell *cell, int plane, const double hand_R[9],
			      const double hand_t[3], double margin_px, double point[3],
			      double dir[3], double s_range[2], double *chord_px);
/* The noise-free image of that visible stripe: n points (uv, 2 n distorted
 * pixels) evenly spaced in image arc length from one end of the visible
 * segment to the other; n = 1 is its middle. LC_EDEGENERATE when the stripe
 * is not in view, LC_EINTERNAL when a point inside the view does not
 * project (n >= 1). */
int lc_stripe_image_points(const lc_cell *cell, int plane, const double hand_R[9],
			   const double hand_t[3], double margin_px, int n, double *uv);
/* The same for a visible segment found already (point, dir, s_range of
 * lc_stripe_visible_segment), the arc length tabulated at arc_samples points
 * (2..LC_STRIPE_ARC_SAMPLES; lc_stripe_image_points uses the most, a few
 * times n is enough for n points). LC_EINVAL for bad counts. */
#define LC_STRIPE_ARC_SAMPLES 512
int lc_stripe_segment_points(const lc_cell *cell, const double point[3], const double dir[3],
			     const double s_range[2], int n, int arc_samples, double *uv);

/* --- the point laser's spot (src/cell/point.c) --- */
/* dir made unit and point moved along the ray to its foot from the origin
 * (point . dir = 0), the form lc_cell keeps; -1 when |dir| is 0. */
int lc_point_ray_normalize(double point[3], double dir[3]);
/* Where the ray of hand pose (R, t) meets working plane `plane`, base frame:
 * X = R p + t + lambda R d with lambda > 0. LC_EINVAL for a plane not in the
 * cell or a cell without a point laser, LC_EDEGENERATE when the ray is
 * parallel to the plane or meets it behind the laser. */
int lc_spot_base(const lc_cell *cell, int plane, const double hand_R[9], const double hand_t[3],
		 double X[3]);
/* The spot's noise-free image (distorted pixels), or LC_EDEGENERATE when it
 * does not project or lies outside the image less margin_px. */
int lc_spot_image_point(const lc_cell *cell, int plane, const double hand_R[9], const double hand_t[3],
			double margin_px, double uv[2]);

#ifdef __cplusplus
}
#endif
#endif
