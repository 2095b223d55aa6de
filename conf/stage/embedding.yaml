# SRTD's embedding pre-training (appendix Table 3 and the authors' code, shared/paper/README.md);
# its budget is scale.embedding (epochs, batch size). Artifacts: <run>/embedding/{stage.json,checkpoint.pt}.
_target_: srtd_torchrl.stages.EmbeddingStage
n: 4                             # Table 3: sub-trajectory length (Table 6 sweeps 2..32)
latent_dim: 4                    # Table 3
skill_hidden: [256, 256, 256]    # Table 3: q_phi, p_phi
task_hidden: [256, 256]          # Table 3: q_theta, p_theta
lr: 1.0e-4                       # Table 3
weight_decay: 1.0e-3             # authors' code, on every embedding network
mmd_weight: 100.0                # authors' code: effective lambda
sr_weight: 0.01                  # authors' code: weight of L_SR (0 gives TE); on relative rewards (R <= ~1)
                                 # it left z unaligned with b after 30 epochs, 1.0 aligned it (README, Table 1)
kernel: imq                      # authors' code: inverse multiquadric
kernel_scale: 2.0                # authors' code: C = 2 * latent_dim * 2
residual_task_decoder: false     # true: p_theta predicts s' - s, not s' (not the paper's; README, Table 1)
row_blocks: true                 # training batches' rows in blocks, one per thread, on numpy's one-thread BLAS
                                 # (1.2-1.3x per update here; false: PyTorch's kernels; benchmarks/README.md)
precision: fp32                  # bf16: autocast's forward (bf16 activations), float32 gradient sums; needs
                                 # AVX512-BF16 or AMX on a CPU (faster here; benchmarks/README.md, bfloat16 products)
