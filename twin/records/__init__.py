"""What a run produces, declared: its record (`trajectory`), its summary (`summary`: the
typed `Summary`, summary.json's declaration) and the requirements stated on it
(`requirements`: declared for the scenario's schema, judged on a summary). Below the config,
which states requirements on the summary's fields."""
