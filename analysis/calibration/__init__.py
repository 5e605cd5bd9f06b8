"""Vision-based calibration of the base attachment points ^cA_i (2006 paper, Section V; 2005 paper).

Data: the two edges h^e1, h^e2 of every leg (eq. 15-16) in n_c configurations and the encoder
leg lengths q. Estimators, each returning ^cA_i with a per-point covariance:

- `estimate_linear`: eq. (37)-(39), per leg, h^e . A_i = -R stacked over the configurations; no prior
  on the geometry nor on the camera pose. Identifies ^cA_i only.
- `estimate_refined`: maximum likelihood (least squares on both tangent components of every
  edge, residuals weighted by the noise of Section VI-A) of a bundle adjustment with the encoder
  lengths and a rigid platform. Parameters: ^cA_i (18), platform points ^eB_i (18), joint offsets
  dq_i (6, true length = q_i + dq_i) and the platform poses X_CE_j. Gauge: the platform frame E is
  not observable (X_CE_j G, G^-1 ^eB_i give the same images); it is fixed by X_CE_0 = identity
  (E = C in the first configuration). The base frame W is not observable either (the camera sees
  only the A_i of the base): the camera-to-base pose is reported for W defined as the frame in
  which the estimated A_i best fit the nominal design (`camera_to_base_from_design`).
- `crlb_linear`, `crlb_refined`: Cramer-Rao bounds of the two parameterizations (leg directions
  free per configuration, resp. the bundle above) for Gaussian noise of the same covariance as the
  model of Section VI-A: sigma^2 = amplitude^2 / 9 per tangent component (axis uniform on S^2 gives
  E[(a x h)(a x h)^T] = (I - h h^T)/3, angle uniform gives E[theta^2] = amplitude^2/3). The real noise
  has bounded support, where the regular CRLB does not apply; the Gaussian bound is the covariance
  of the best linear unbiased (least-squares) estimator of the linearized problem.
"""
from legvision.analysis.calibration.bundle import (
                                                   ENCODER_STD_M,
                                                   IMPLEMENTATIONS,
                                                   METHODS,
                                                   _BundleModel,
                                                   _edge_weights,
                                                   _global_covariance,
                                                   _initial_bundle,
                                                   _initial_bundle_partial,
                                                   _is_fast,
                                                   analytic_normal_blocks,
                                                   central_difference_normal_blocks,
                                                   rigid_fit_batch,
                                                   _jacobians,
                                                   _levenberg_marquardt,
                                                   _normal_blocks,
                                                   _PerLegModel,
                                                   _schur,
                                                   camera_to_base_from_design,
                                                   estimate,
                                                   estimate_refined,
                                                   estimate_refined_reference,
                                                   predicted_edges_jacobian,
                                                   partial_mask,
                                                   predicted_edges,
                                                   rigid_fit,
                                                   tangent_basis,
)
from legvision.analysis.calibration.crlb import crlb, crlb_linear, crlb_refined, rms_point_error_bound
from legvision.analysis.calibration.linear import CalibrationEstimate, estimate_linear, estimate_linear_batch
from legvision.models.calibration_problem import (
                                                   CalibrationProblem,
                                                   assemble,
                                                   check_leg_observability,
                                                   extremal_configurations,
                                                   extremal_leg_lengths,
                                                   kinematic_edges,
                                                   noise_sigma,
)

__all__ = [name for name in dir() if not name.startswith("__")]
