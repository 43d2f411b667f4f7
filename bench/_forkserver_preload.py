"""What multiprocessing's forkserver preloads for `bench.writer_start`: the writer's modules
and its software versions, found once (as the writer server finds them), so that each forked
writer starts as the server's do."""

from twin.outputs.recording import writer

VERSIONS = writer.versions()
