// The Jet instantiations of the per-sample cost (src/solver/sample_cost.hpp)
// and the hand-pose prior of the errors-in-variables refinement: kept out of
// refine.cpp so that each translation unit stays small to compile.
#include "solver/sample_cost.hpp"

#include <cmath>

namespace lc {

SampleCostBase *new_sample_cost(const double *R0, const SampleData *d, bool with_pose)
{
	if (with_pose)
		return new SampleCostT<true>(R0, d);
	return new SampleCostT<false>(R0, d);
}

namespace {

class PosePrior final : public ceres::SizedCostFunction<kPoseBlock, kPoseBlock> {
public:
	PosePrior(double sigma_mm, double sigma_deg)
	{
		const double rad = sigma_deg * M_PI / 180;
		for (int i = 0; i < 3; i++) {
			w_[i] = rad > 0 ? 1 / rad : 0;
			w_[3 + i] = sigma_mm > 0 ? 1 / sigma_mm : 0;
		}
	}

	bool Evaluate(double const *const *p, double *res, double **jac) const override
	{
		for (int i = 0; i < kPoseBlock; i++)
			res[i] = w_[i] * p[0][i];
		if (jac && jac[0])
			for (int i = 0; i < kPoseBlock; i++)
				for (int j = 0; j < kPoseBlock; j++)
					jac[0][kPoseBlock * i + j] = i == j ? w_[i] : 0;
		return true;
	}

private:
	double w_[kPoseBlock];
};

}  // namespace

ceres::CostFunction *new_pose_prior(double sigma_mm, double sigma_deg)
{
	return new PosePrior(sigma_mm, sigma_deg);
}

}  // namespace lc
