# Tiny backbone (4 layers, 12x64) on the bundled synthetic dataset; the quick start's text-to-motion stage
seed_everything: 0
model:
  class_path: motioncraft.training.TextToMotionTraining
  init_args:
    size: tiny
    text_backend: minilm
    text_width: 256
    lr: 2.0e-4
    min_lr: 2.0e-5
    warmup_steps: 50
    cond_dropout: 0.1
data:
  class_path: motioncraft.data.datamodule.MotionDataModule
  init_args:
    data_dir: data/synth
    task: t2m
    batch_size: 32
    min_frames: 40
    max_frames: 196
    num_workers: 0
trainer:
  max_steps: 2000
  accelerator: auto
  devices: 1
  precision: 32-true
  default_root_dir: runs/t2m-tiny-synth
  log_every_n_steps: 10
  val_check_interval: 500
  check_val_every_n_epoch: null
  gradient_clip_val: 1.0
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: "${trainer.default_root_dir}", name: logs}
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: "${trainer.default_root_dir}", name: tb}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {dirpath: "${trainer.default_root_dir}/checkpoints", save_last: true, every_n_train_steps: 250, save_top_k: -1}
    - class_path: lightning.pytorch.callbacks.RichProgressBar
    - class_path: lightning.pytorch.callbacks.LearningRateMonitor
      init_args: {logging_interval: step}
    - class_path: motioncraft.training.ExportModel
