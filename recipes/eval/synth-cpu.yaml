# CPU-sized text-motion retrieval evaluator (2 layers x 128, clips of 40-120 frames) on the bundled synthetic dataset; writes runs/eval-synth-cpu/evaluator
# Loss L_rec + 1e-5 KL + 1e-5 L_E + 0.1 InfoNCE (temperature 0.1, TMR's caption filtering at 0.8), AdamW 1e-4.
# Validation logs R-Precision top-1/2/3 (batches of 32) and MM-Dist of the ground-truth pairs.
seed_everything: 0
model:
  class_path: motioncraft.evaluation.training.EvaluatorModule
  init_args:
    text_backend: minilm
    latent_dim: 128
    ff_dim: 512
    num_layers: 2
    num_heads: 4
    dropout: 0.1
    lr: 3.0e-4
    recons_weight: 1.0
    kl_weight: 1.0e-5
    latent_weight: 1.0e-5
    contrastive_weight: 0.1
    temperature: 0.1
    threshold_selfsim: 0.8
data:
  class_path: motioncraft.data.datamodule.MotionDataModule
  init_args:
    data_dir: data/synth
    task: t2m
    batch_size: 32
    min_frames: 40
    max_frames: 120
    num_workers: 0
trainer:
  max_steps: 1500
  accelerator: auto
  devices: 1
  precision: 32-true
  default_root_dir: runs/eval-synth-cpu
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
      init_args: {dirpath: "${trainer.default_root_dir}/checkpoints", save_last: true, every_n_train_steps: 500, save_top_k: -1}
    - class_path: lightning.pytorch.callbacks.RichProgressBar
    - class_path: lightning.pytorch.callbacks.LearningRateMonitor
      init_args: {logging_interval: step}
    - class_path: motioncraft.evaluation.training.ExportEvaluator
