"""Learning algorithms that know no env: DAgger's loss, schedule and label routing (`dagger`), the
out-of-core aggregate set of labelled 30-step sequences (`aggregate`) and the student's retraining on it
(`distill`); their open choices are `config.DaggerConfig`."""
