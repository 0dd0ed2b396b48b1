# Speech control branch on the bundled synthetic dataset: the quick start's stage 2 (a few minutes on a CPU)
# Needs the stage-1 model of recipe t2m/tiny-synth in runs/t2m-tiny-synth/model and data/synth with speech
# features. Writes the branch to runs/s2g-tiny-synth/branch.
modalities: [speech]
seed_everything: 0
model:
  class_path: motioncraft.training.ControlTraining
  init_args:
    backbone: runs/t2m-tiny-synth/model
    modality: speech
    num_blocks: null   # the plugin default (K = 2), capped at the backbone depth
    unfreeze: none
    encoder: {hidden_dim: 64, num_layers: 3}
    cond_dropout: 0.1
    lr: 2.0e-4
    min_lr: 2.0e-5
    warmup_steps: 20
    # the root translation's terms weigh 30x: real speakers stand still (0.4 mm a frame) and the unweighted loss let
    # the branch keep the backbone's bob (benchmarks/RESULTS.md, "Trajectory control branch and a still speaker")
    loss_weights: {trans: 30}
    velocity_loss_weights: {trans: 30}
data:
  class_path: motioncraft.data.datamodule.MotionDataModule
  init_args:
    data_dir: data/synth
    modality: speech
    window: 64
    stride: 64
    batch_size: 32
    num_workers: 0
trainer:
  max_steps: 300
  accelerator: auto
  devices: 1
  precision: 32-true
  default_root_dir: runs/s2g-tiny-synth
  log_every_n_steps: 10
  val_check_interval: 100
  check_val_every_n_epoch: null
  gradient_clip_val: 1.0
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: "${trainer.default_root_dir}", name: logs}
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: "${trainer.default_root_dir}", name: tb}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {dirpath: "${trainer.default_root_dir}/checkpoints", save_last: true, every_n_train_steps: 100, save_top_k: -1}
    - class_path: lightning.pytorch.callbacks.RichProgressBar
    - class_path: lightning.pytorch.callbacks.LearningRateMonitor
      init_args: {logging_interval: step}
    - class_path: motioncraft.training.ExportBranch
