"""Configuration of RASNet (the paper's Recursive Adaptive Spiking Network) and its GMM head.

Every component of the paper can be switched off here for ablation; the defaults build the full
model at a CPU-friendly size. Where the paper is ambiguous the choice is a field, documented below
and in ``modeling_rasnet``.

Shapes at the default input (W x H = 128 x 96, ``channels=(16, 32, 64, 96)``):

    image        3 x 96 x 128
    F0 (stem)   16 x 24 x 32      stride 4   (eq:stem)
    F1          32 x 12 x 16      stride 8   (stage 1: two blocks at 16 ch, then 3x3/2 conv)
    F2          64 x  6 x  8      stride 16
    F3          96 x  3 x  4      stride 32
    F_f         96 x 12 x 16      (fusion at F1's resolution, F3's width)
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

STEM_STRIDE = 4  # eq:stem: the stem reduces the image to H/4 x W/4.
NUM_STAGES = 3   # the paper's three hierarchical stages.


class GMMConfig(BaseModel):
    """The Gaussian mixture over demonstrated joint configurations (eq:GMM, eq:regression)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    # --- the mixture (scikit-learn EM)
    n_components: int = Field(6, ge=1, description="K; the paper uses 6. Reduced if N < K.")
    reg_covar_scale: float = Field(
        1e-2, gt=0, description="covariance floor as a fraction of the mean per-joint variance "
        "(about 40 samples cannot pin a 6-D full covariance per component)")
    reg_covar_min: float = Field(1e-8, gt=0, description="absolute floor of reg_covar (rad^2)")
    n_init: int = Field(5, ge=1)
    max_iter: int = Field(500, ge=1)
    seed: int = 0
    # --- refinement of a_in
    mode: Literal["snap", "none", "gate", "blend"] = Field(
        "snap", description="snap: the paper's rule, a* = mean of the nearest component; none: "
        "a* = a_in; gate: a* = a_in, refused when its log-likelihood falls below the calibrated "
        "threshold; blend: pull a_in toward the nearest mean, more the farther it is")
    gate_percentile: float = Field(1.0, ge=0, le=100,
                                   description="threshold = this percentile of the training "
                                   "samples' log-likelihoods (percent)")
    gate_margin: float = Field(0.0, ge=0, description="nats subtracted from the percentile")
    blend_inner: float = Field(0.9, gt=0, lt=1, description="chi^2 probability under which "
                               "blend keeps a_in unchanged")
    blend_outer: float = Field(0.999, gt=0, lt=1, description="chi^2 probability beyond which "
                               "blend snaps fully to the mean")

    @model_validator(mode="after")
    def _blend_order(self) -> GMMConfig:
        if self.blend_outer <= self.blend_inner:
            raise ValueError(f"blend_outer must exceed blend_inner; got {self.blend_outer} <= "
                             f"{self.blend_inner}")
        return self


class RASNetConfig(BaseModel):
    """Architecture of RASNet; ``type`` tags it in checkpoints."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    type: Literal["rasnet"] = "rasnet"

    # --- input (pixels); both must be multiples of 32 (stem /4, then three /2 stages)
    image_width: int = Field(128, ge=32)
    image_height: int = Field(96, ge=32)

    # --- extra input channels (see README "Input channels")
    target_channel: Literal["none", "box", "mask"] = Field(
        "none", description="a 4th input channel marking the skill's target object, from the "
        "grounding (InputContract.grounding): its filled box or its mask, at the input size. "
        "It says which object to act on when several are visible, and hands the network the "
        "object's location, which 30-odd demonstrations cannot teach it to find")
    coord_channels: bool = Field(
        False, description="CoordConv: two constant channels (x and y in [-1, 1]) appended to "
        "the input inside the network, so the stem's convolutions see where they are")

    # --- widths: channels[0] is the stem (F0); channels[s] the output of stage s (F_s)
    channels: tuple[int, int, int, int] = (16, 32, 64, 96)
    blocks_per_stage: int = Field(2, ge=1, description="RASNet blocks per stage; the paper: 2")
    norm: Literal["layer", "batch"] = Field(
        "layer", description="normalisation inside blocks (pre-norm residual); the stem keeps "
        "the paper's BatchNorm either way")

    # --- Spatial Mixing Block: ADM, RoPE, WKV (eq:adm, eq:rope, eq:wkv)
    use_smb: bool = Field(True, description="False: no Spatial Mixing Block (its residual "
                          "branch is dropped, X passes on unchanged)")
    use_cmb: bool = Field(True, description="False: no Channel Mixing Block (eq:channel; its "
                          "residual branch is dropped)")
    use_adm: bool = Field(True, description="False: a static learned per-channel decay W")
    use_rope: bool = True
    rope_mode: Literal["axial", "sum"] = Field(
        "axial", description="sum: the paper's theta_j*(x_h + x_w), which cannot tell apart "
        "pixels with equal x_h + x_w; axial: half the channel pairs rotate with x_h, half with x_w")
    rope_base: float = Field(10000.0, gt=1)
    use_wkv: bool = Field(True, description="False: WKV is replaced by wkv_fallback")
    wkv_fallback: Literal["identity", "mean"] = Field(
        "identity", description="identity: WKV_i = v_i; mean: every token gets the mean of V")
    patch_size: int = Field(
        16, ge=1, description="side of a WKV token in INPUT pixels (the paper's 16x16 patches); "
        "at a stage of stride s a token is a (patch_size/s)^2 block of feature pixels, at least 1")
    scan: Literal["forward", "bidirectional"] = Field(
        "forward", description="forward: one raster scan as in the paper; bidirectional: the mean "
        "of a forward and a reversed scan, so every patch sees the whole image")

    # --- Spiking Dense Feature Extraction (eq:spacial, eq:psnl, eq:spike)
    use_spiking_branch: bool = Field(True, description="False: no parallel dense/spiking branch")
    dense_layers: int = Field(3, ge=1, description="dense-block layers of growth C: F_k has "
                              "(1 + dense_layers) * C channels (the paper: 4C)")
    reduction: int = Field(4, ge=1, description="r: B_k and D_k have C / r channels")
    gram_mode: Literal["channel", "pixel"] = Field(
        "channel", description="channel: X_k = B_k Ibar B_k^T with B_k of shape (C/r, n) and "
        "Ibar n x n as defined, i.e. a centred (C/r x C/r) covariance; pixel: the n x n pixel "
        "Gram the text describes (features centred over pixels, scaled by r/C)")
    use_spike_neuron: bool = Field(True, description="False: A(F_k) = F_k (no spiking)")
    spike_timesteps: int = Field(4, ge=1, description="T: the frame is presented T times")
    spike_threshold: float = Field(1.0, description="u_th")
    spike_reset: float = Field(0.0, description="V_reset")
    tau_min: float = Field(0.5, gt=0, description="tau = tau_min + softplus(.) (time steps)")
    tau_hidden: int = Field(4, ge=1, description="m: channels per timestep of the tau network")
    surrogate: Literal["sigmoid", "atan"] = "sigmoid"
    surrogate_alpha: float = Field(4.0, gt=0, description="surrogate sharpness")
    detach_reset: bool = Field(False, description="stop gradients through the reset term")

    # --- Guided Self-attention (eq:GSNET)
    use_gsm: bool = Field(True, description="False: the branches are merged by a 1x1 conv + add")
    gsm_heads: int = Field(1, ge=1, description="attention heads; the cost grows as heads * n^2")
    gsm_rel_bias: bool = Field(True, description="learned relative position bias B")

    # --- fusion and head (eq:ain)
    use_fusion: bool = Field(True, description="False: the head sees F3 alone")
    head_channels: int = Field(16, ge=1, description="output channels of the head's 3x3 conv")
    head_pool: Literal["flatten", "mean", "softargmax"] = Field(
        "flatten", description="flatten keeps where things are in the image (the joint target "
        "depends on it) with one weight per position; mean pools it away; softargmax reads "
        "each head channel as a keypoint (softmax over positions, expected x and y), so the "
        "linear layer sees coordinates")
    head_target: Literal["none", "map", "centroid"] = Field(
        "none", description="with a target channel, a skip from it to the head past the "
        "stages (whose global mixing spreads it over the map): map: the channel, area-resized "
        "to F_f's size, beside F_f; centroid: the target's mean and spread of x and y in "
        "[-1, 1], measured on the input-resolution channel (sub-pixel), beside the pooled "
        "features, so the linear layer can read the position of the object directly")
    centroid_degree: int = Field(
        1, ge=1, le=3, description="with head_target centroid: also give the linear layer the "
        "monomials of the target's mean x and y up to this degree (2: x^2, xy, y^2). The joints "
        "are a smooth but not a linear function of where the object is in the image; measured "
        "on the side_grasp demos, a ridge fit of degree 1 in the grounded box's centroid puts "
        "the hand 1.8 cm (median) off the demonstrated key pose, degree 2 1.0 cm")
    centroid_anchor: Literal["mean", "base"] = Field(
        "mean", description="with head_target centroid: which point of the target the "
        "features (and their monomials) place. mean: the region's centroid, with its spread in "
        "x and y. base: where a standing object meets the table, the bottom of the region "
        "(mean y + sqrt(3) std y, exact for an upright rectangle), with the spread in x only: "
        "the centroid of a taller object sits higher in the frame than a can's at the same "
        "spot, and a network trained on cans of one height read it as a can further away")
    centroid_prior: bool = Field(
        False, description="with head_target centroid: a second linear map from the centroid "
        "features (mean, spread and monomials, as measured) to the joints, added to the "
        "head's output, fitted in closed form (ridge, per joint over the samples that "
        "demonstrate it) on the training split before the first epoch and then frozen; the "
        "head's linear layer starts at zero, so training starts from the ridge fit and the "
        "network learns what the frame adds to it. Measured on the grippers' side_grasp "
        "demos, ridge from the centroid alone misses the can's axis by 0.5-0.9 cm on unseen "
        "scenes where the head, given the same centroid, learned a fit 1.9-2.8 cm off")
    state_input: bool = Field(
        False, description="proprioception, beyond the paper: the predicted joints as they "
        "are when the skill starts (output_dim values, radians) are given to the head's "
        "linear layer beside its other features, and to the centroid prior's fit. A key pose "
        "that depends on how the arm already holds something is not a function of the frame: "
        "the humanoid's handover is reached from a side grasp taken thumb up or thumb down "
        "(wrist roll about -1.7 or +1.9 rad, shoulder yaw 1.3 or -0.15), the same frame either "
        "way, and the arm's five-constraint target leaves a one-parameter family of joint "
        "solutions the demonstrator's IK picks from where the arm starts")
    head_norm: bool = Field(
        False, description="standardise the linear layer's inputs (BatchNorm1d without "
        "affine parameters): keypoint coordinates and the target centroid vary by a few "
        "tenths, so without it the readout needs large weights, which Adam grows by ~lr a "
        "step, far slower than the body memorises 30-odd frames")
    head_dropout: float = Field(0.0, ge=0, lt=1)
    output_dim: int = Field(6, ge=1, description="number of arm joints (radians)")

    # --- GMM refinement
    gmm: GMMConfig = GMMConfig()

    @model_validator(mode="after")
    def _check_shapes(self) -> RASNetConfig:
        total = STEM_STRIDE * 2**NUM_STAGES
        for name in ("image_width", "image_height"):
            if getattr(self, name) % total:
                raise ValueError(f"{name} must be a multiple of {total}; got {getattr(self, name)}")
        for s in range(NUM_STAGES):
            c = self.channels[s]
            if c % self.gsm_heads:
                raise ValueError(f"channels[{s}]={c} must be divisible by gsm_heads="
                                 f"{self.gsm_heads}")
            pair = 4 if self.rope_mode == "axial" else 2
            if self.use_rope and c % pair:
                raise ValueError(f"channels[{s}]={c} must be divisible by {pair} for "
                                 f"{self.rope_mode} RoPE")
            if c // self.reduction < 1:
                raise ValueError(f"channels[{s}]={c} // reduction={self.reduction} is 0")
            h, w = self.stage_size(s)
            p = self.patch_side(s)
            if h % p or w % p:
                raise ValueError(f"patch_size={self.patch_size} gives {p}-pixel tokens at stage "
                                 f"{s + 1} ({h}x{w}), which do not tile it")
        return self

    @model_validator(mode="after")
    def _head_target(self) -> RASNetConfig:
        if self.head_target != "none" and self.target_channel == "none":
            raise ValueError("head_target needs a target channel (target_channel box or mask)")
        if self.centroid_prior and self.head_target != "centroid":
            raise ValueError("centroid_prior needs head_target centroid")
        return self

    @property
    def extra_features(self) -> int:
        """Count the values the head's linear layer and the prior get beside the pooled features.

        The target's centroid features (``head_target="centroid"``), then the state.
        """
        n_moments = 4 if self.centroid_anchor == "mean" else 3
        monomials = sum(d + 1 for d in range(2, self.centroid_degree + 1))
        centroid = (n_moments + monomials) * (self.head_target == "centroid")
        return centroid + self.output_dim * self.state_input

    @property
    def input_channels(self) -> int:
        """Channels the network's forward takes: RGB, plus the target channel if any."""
        return 3 + (self.target_channel != "none")

    def stage_size(self, stage: int) -> tuple[int, int]:
        """(height, width) in pixels of the features the blocks of ``stage`` (0-based) see."""
        stride = STEM_STRIDE * 2**stage
        return self.image_height // stride, self.image_width // stride

    def patch_side(self, stage: int) -> int:
        """Side, in feature pixels, of one WKV token at ``stage`` (0-based)."""
        return max(1, self.patch_size // (STEM_STRIDE * 2**stage))
