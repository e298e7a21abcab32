"""SuperTuxKart's characters (Debian supertuxkart-data) as a RigNet-layout dataset."""
