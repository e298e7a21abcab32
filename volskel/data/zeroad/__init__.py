"""Real artist rigs from the game 0 A.D. (Wildfire Games, CC BY-SA 3.0), read from Debian's
``0ad-data`` package: PMD meshes, standard skeletons, and the rules that turn them into a
RigNet-layout dataset."""
