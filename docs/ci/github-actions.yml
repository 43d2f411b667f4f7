# A GitHub Actions workflow for a paper path's repository that uses the twin: it installs
# nipstwin, runs a scenario headless with its requirements, keeps the recordings and the JUnit
# report, and compares the run with a committed baseline run. Copy to
# .github/workflows/twin.yml and adapt SCENARIO and BASELINE.
name: twin
on: [push, pull_request]

env:
  # The pip requirement of the twin, as your organisation distributes it: a version on your
  # package index, a wheel's URL, or a git URL with a tag.
  NIPSTWIN: nipstwin==0.1.0
  SCENARIO: scenarios/my-path.toml      # your scenario, with its [[requirements]]
  BASELINE: baselines/my-path           # a committed run directory (`twin run ... --out`)

jobs:
  twin:
    runs-on: ubuntu-latest
    timeout-minutes: 30
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Install the twin
        run: python -m pip install "$NIPSTWIN"
      - name: Run the scenario on the twin, judge its requirements
        # Exit 0: every requirement passed; 3: one failed (the build fails); 1: the run
        # failed; 2: bad input. Progress is printed as plain lines in the log.
        run: twin run "$SCENARIO" --plant mujoco --out out/run --junit out/junit-run.xml
      - name: Compare with the baseline
        if: always()
        run: twin compare "$BASELINE" out/run --atol-m 1e-6 --atol-rad 1e-5 --atol-rate 1e-3 --figure out/compare.png --junit out/junit-compare.xml
      - name: Keep the recordings and the reports
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: twin-run
          path: out/
      - name: Show the JUnit reports
        if: always()
        uses: mikepenz/action-junit-report@v4
        with:
          report_paths: out/junit-*.xml
