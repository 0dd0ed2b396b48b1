# MotionCraft-Basic: the paper's Tiny backbone (4 layers, 12x64) on the HumanML3D subset of MC-Bench
# Paper setting (docs/design.md §3-4): Adam 2e-4 -> 2e-5 cosine, batch 64 per GPU, 1000-step linear schedule,
# x0 prediction, 10% text dropout. The paper reports ~48 h on 8x V100; max_steps is our choice.
# Scale out with overrides, e.g. trainer.devices=8 trainer.num_nodes=2 (DDP via Lightning).
seed_everything: 0
model:
  class_path: motioncraft.training.TextToMotionTraining
  init_args:
    size: tiny
    text_backend: clip
    text_width: 512
    lr: 2.0e-4
    min_lr: 2.0e-5
    cond_dropout: 0.1
data:
  class_path: motioncraft.data.datamodule.MotionDataModule
  init_args:
    data_dir:
      - data/mcbench/humanml3d
    task: t2m
    batch_size: 64
    min_frames: 40
    max_frames: 196
    num_workers: 8
trainer:
  max_steps: 300000
  accelerator: auto
  devices: auto
  strategy: auto
  precision: bf16-mixed
  default_root_dir: runs/t2m-basic-humanml3d
  log_every_n_steps: 50
  val_check_interval: 5000
  check_val_every_n_epoch: null
  gradient_clip_val: 1.0
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: "${trainer.default_root_dir}", name: logs}
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: "${trainer.default_root_dir}", name: tb}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {dirpath: "${trainer.default_root_dir}/checkpoints", save_last: true, every_n_train_steps: 5000, save_top_k: -1}
    - class_path: lightning.pytorch.callbacks.RichProgressBar
    - class_path: lightning.pytorch.callbacks.LearningRateMonitor
      init_args: {logging_interval: step}
    - class_path: motioncraft.training.ExportModel
