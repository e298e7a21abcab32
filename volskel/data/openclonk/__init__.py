"""OpenClonk's rigged creatures (Debian ``openclonk-data``) as a RigNet-layout dataset."""
