"""Playing a controller: simulated plays against an environment (`tmpdsl.play.simulate`) and
their pictures (`tmpdsl.play.render`)."""
