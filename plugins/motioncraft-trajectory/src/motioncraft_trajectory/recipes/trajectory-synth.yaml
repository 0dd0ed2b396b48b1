# Trajectory control branch on the bundled synthetic dataset: stage 2 on a frozen backbone (a few minutes on a CPU).
# Needs the stage-1 model of recipe t2m/tiny-synth in runs/t2m-tiny-synth/model (or the quick start's: override
# model.init_args.backbone=OUT/runs/t2m/model) and data/synth-trajectory, the synthetic set with each sequence's own
# root path as its trajectory track: 'python -m motioncraft_trajectory.dataset data/synth data/synth-trajectory'.
# Windows are the spec's 120 frames every 30. Writes the branch to runs/trajectory-tiny-synth/branch.
modalities: [trajectory]
seed_everything: 0
model:
  class_path: motioncraft.training.ControlTraining
  init_args:
    backbone: runs/t2m-tiny-synth/model
    modality: trajectory
    num_blocks: null   # the plugin default (2), capped at the backbone depth
    unfreeze: none
    encoder: {hidden_dim: 64, num_layers: 3}
    cond_dropout: 0.1
    lr: 5.0e-4
    min_lr: 2.0e-5
    warmup_steps: 20
    # the path drives 3 of the 322 values (the root translation): weighted 100x, the branch learns to follow it
    # within the budget; unweighted its loss did not fall in 300 steps (benchmarks/RESULTS.md, "Trajectory control
    # branch")
    loss_weights: {trans: 100}
    velocity_loss_weights: {trans: 100}
data:
  class_path: motioncraft.data.datamodule.MotionDataModule
  init_args:
    data_dir: data/synth-trajectory
    modality: trajectory  # fixed windows with their paths; window and stride default to the spec's (120, 30)
    batch_size: 8
    num_workers: 0
trainer:
  max_steps: 300
  accelerator: auto
  devices: 1
  precision: 32-true
  default_root_dir: runs/trajectory-tiny-synth
  log_every_n_steps: 10
  val_check_interval: 300
  check_val_every_n_epoch: null
  gradient_clip_val: 1.0
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: "${trainer.default_root_dir}", name: logs}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {dirpath: "${trainer.default_root_dir}/checkpoints", save_last: true, every_n_train_steps: 100, save_top_k: -1}
    - class_path: lightning.pytorch.callbacks.LearningRateMonitor
      init_args: {logging_interval: step}
    - class_path: motioncraft.training.ExportBranch
