# A GitLab CI job for a paper path's repository that uses the twin: install nipstwin, run a
# scenario headless with its requirements, keep the recordings and the JUnit reports (shown
# in the merge request), compare with a committed baseline run. Copy into .gitlab-ci.yml.
twin:
  image: python:3.11
  variables:
    # The pip requirement of the twin, as your organisation distributes it: a version on your
    # package index, a wheel's URL, or a git URL with a tag.
    NIPSTWIN: nipstwin==0.1.0
    SCENARIO: scenarios/my-path.toml    # your scenario, with its [[requirements]]
    BASELINE: baselines/my-path         # a committed run directory (`twin run ... --out`)
  script:
    - python -m pip install "$NIPSTWIN"
    # Exit 0: every requirement passed; 3: one failed (the job fails); 1: the run failed;
    # 2: bad input. Both steps run; the job fails if either does.
    - status=0
    - twin run "$SCENARIO" --plant mujoco --out out/run --junit out/junit-run.xml || status=$?
    - twin compare "$BASELINE" out/run --atol-m 1e-6 --atol-rad 1e-5 --atol-rate 1e-3 --figure out/compare.png --junit out/junit-compare.xml || status=$?
    - exit $status
  artifacts:
    when: always
    paths:
      - out/
    reports:
      junit: out/junit-*.xml
