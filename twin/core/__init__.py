"""The core: the paper's equations (`model`), closed-form contact physics (`contact_theory`),
the integrator rule (`integrate`), the model files read without MuJoCo (`model_files`: where
they are, the gains and contact bits they carry), the typed tables and their errors (`schema`,
`errors`), the kernel marker (`kernel`) and units (`units`). No simulator, no scenario file:
the layer every other one, the controllers included, may import."""
