# Consistency distillation of the quick-start backbone into a 4-step one (latent-consistency style, as MotionLCM):
# the student starts as a copy of the teacher and learns to jump along the teacher's guided DDIM-50 ODE.
# Set model.teacher to your stage-1 bundle; the student lands in runs/distill-consistency-synth/model and
# generates with `--sampler consistency --steps 4` by default (its config.json records it).
seed_everything: 0
model:
  class_path: motioncraft.training.ConsistencyDistillation
  init_args:
    teacher: runs/t2m-quickstart-synth/model
    steps: 4
    text_guidance: null      # the generation schedule w(t) = 1 + 6.5 t/T is distilled in
    ema_decay: 0.95
    velocity_loss_weight: 0.0 # measured at 1: no change in jitter or FID (benchmarks/RESULTS.md)
    fresh_noise: 1.0          # the sampler the student records: Song et al.'s fresh noise ...
    ends_at_zero: true        # ... with the last step at t = 0 (980, 660, 320, 0): a third of the jitter (RESULTS.md)
    cond_dropout: 0.1
    lr: 1.0e-4
    min_lr: 1.0e-5
    warmup_steps: 20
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
  max_steps: 600
  accelerator: auto
  devices: 1
  precision: 32-true
  default_root_dir: runs/distill-consistency-synth
  log_every_n_steps: 10
  val_check_interval: 200
  check_val_every_n_epoch: null
  gradient_clip_val: 1.0
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: "${trainer.default_root_dir}", name: logs}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {dirpath: "${trainer.default_root_dir}/checkpoints", save_last: true, every_n_train_steps: 200, save_top_k: -1}
    - class_path: lightning.pytorch.callbacks.RichProgressBar
    - class_path: lightning.pytorch.callbacks.LearningRateMonitor
      init_args: {logging_interval: step}
    - class_path: motioncraft.training.ExportModel
