# MC-Bench text-motion retrieval evaluator (TMR sizes: latent 256, 6 layers) on the HumanML3D part of MC-Bench; writes runs/eval-mcbench/evaluator
# The paper retrains OpenTMR on the SMPL-X axis-angle layout with L_rec + 1e-5 KL + 1e-5 L_E + 0.1 InfoNCE.
# Trained on real captions only: BEAT2/FineDance pseudo-captions repeat per speaker/song and would teach
# retrieval of templates, not of motion. R-Precision / MM-Dist use this evaluator; FID_B / FID_H use
# motioncraft.evaluation.features and need no training. The paper's text tower is CLIP (text_backend: clip,
# if its weights are on disk); MiniLM is the offline default.
seed_everything: 0
model:
  class_path: motioncraft.evaluation.training.EvaluatorModule
  init_args:
    text_backend: minilm
    latent_dim: 256
    ff_dim: 1024
    num_layers: 6
    num_heads: 4
    dropout: 0.1
    lr: 1.0e-4
    recons_weight: 1.0
    kl_weight: 1.0e-5
    latent_weight: 1.0e-5
    contrastive_weight: 0.1
    temperature: 0.1
    threshold_selfsim: 0.8
data:
  class_path: motioncraft.data.datamodule.MotionDataModule
  init_args:
    data_dir: data/mcbench/humanml3d
    task: t2m
    batch_size: 32
    min_frames: 40
    max_frames: 196
    num_workers: 8
trainer:
  max_steps: 100000
  accelerator: auto
  devices: 1
  precision: 32-true
  default_root_dir: runs/eval-mcbench
  log_every_n_steps: 50
  val_check_interval: 2000
  check_val_every_n_epoch: null
  gradient_clip_val: 1.0
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: "${trainer.default_root_dir}", name: logs}
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: "${trainer.default_root_dir}", name: tb}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {dirpath: "${trainer.default_root_dir}/checkpoints", save_last: true, monitor: val/top3, mode: max, save_top_k: 3}
    - class_path: lightning.pytorch.callbacks.RichProgressBar
    - class_path: lightning.pytorch.callbacks.LearningRateMonitor
      init_args: {logging_interval: step}
    - class_path: motioncraft.evaluation.training.ExportEvaluator
