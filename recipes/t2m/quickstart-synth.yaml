# Quick-start backbone on the bundled synthetic dataset: the Tiny architecture narrowed to 2 layers of 12x32 so a 2-core CPU trains it in minutes
seed_everything: 0
model:
  class_path: motioncraft.training.TextToMotionTraining
  init_args:
    size: tiny
    backbone: {num_layers: 2, part_dim: 32, ff_dim: 128, max_frames: 120}
    text_backend: minilm
    text_width: 128
    text_ff_dim: 512
    lr: 2.0e-4
    min_lr: 2.0e-5
    warmup_steps: 50
    cond_dropout: 0.1
    # the root's ground-plane step weighs 10x in the x0 loss: without it the text does not steer the root in this
    # budget (benchmarks/RESULTS.md, "More walks, and the root's share of the loss")
    loss_weights: {root_ground: 10}
    # the root height normalised by 5 cm instead of its 10 cm spread between clips: the denoiser resolves it at a
    # higher signal-to-noise ratio, and speakers stop bobbing (benchmarks/RESULTS.md, "The root height's scale")
    root_height_std: 0.05
data:
  class_path: motioncraft.data.datamodule.MotionDataModule
  init_args:
    data_dir: data/synth
    task: t2m
    batch_size: 16
    min_frames: 40
    max_frames: 120
    num_workers: 0
trainer:
  max_steps: 1200
  accelerator: auto
  devices: 1
  precision: 32-true
  default_root_dir: runs/t2m-quickstart-synth
  log_every_n_steps: 10
  val_check_interval: 400
  check_val_every_n_epoch: null
  gradient_clip_val: 1.0
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: "${trainer.default_root_dir}", name: logs}
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: "${trainer.default_root_dir}", name: tb}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {dirpath: "${trainer.default_root_dir}/checkpoints", save_last: true, every_n_train_steps: 200, save_top_k: -1}
    - class_path: lightning.pytorch.callbacks.RichProgressBar
    - class_path: lightning.pytorch.callbacks.LearningRateMonitor
      init_args: {logging_interval: step}
    - class_path: motioncraft.training.ExportModel
