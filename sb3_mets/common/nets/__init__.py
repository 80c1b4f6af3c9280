"""The torch modules: NoisyNet layers, the ConvLSTM, the critics' feature extractors (STEE, the state MLP), the
MLP builder, the actor's convolutional LSFV branch, value normalization and the team state's layout; each speed
trick beside what it speeds up."""
