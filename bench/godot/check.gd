# Run by bench/godot_check.py inside a Godot 3 project holding res://rig.glb (imported by the
# editor): every bone but an end marker turned 30 degrees alone about its X and Z axes, the
# surface skinned as Godot skins it (bone global pose x the skin's bind pose, the imported
# weights), and the bones that move no vertex by 0.1% of the mesh's size listed as dead. With a
# PNG path among the arguments, Godot renders the rig posed (elbows, a knee, the head, a wrist,
# every finger curled) from the front, and a second PNG (*_hand.png) close up on the left hand.
# A rig with an animation clip (volskel retarget): the clip played by Godot's AnimationPlayer, the
# root's travel over its frames and the vertices' largest beside it (the limbs' own motion), and
# a third PNG (*_anim.png) a third of the way into the clip.
extends SceneTree

func find(n, cls):
	if n.is_class(cls):
		return n
	for c in n.get_children():
		var r = find(c, cls)
		if r != null:
			return r
	return null

func skinned(mi, sk, arrays, bind_bone, poses):
	# Godot's skinning of the surface's vertices: sum_i w_i * (bone global pose * bind pose) * v
	var verts = arrays[Mesh.ARRAY_VERTEX]
	var bones = arrays[Mesh.ARRAY_BONES]
	var weights = arrays[Mesh.ARRAY_WEIGHTS]
	var out = PoolVector3Array()
	out.resize(verts.size())
	var mats = []
	for b in range(bind_bone.size()):
		mats.append(sk.get_bone_global_pose(bind_bone[b]) * poses[b])
	for v in range(verts.size()):
		var p = Vector3()
		for k in range(4):
			var w = weights[v * 4 + k]
			if w > 0.0:
				p += mats[bones[v * 4 + k]].xform(verts[v]) * w
		out[v] = p
	return out

func _init():
	var scene = load("res://rig.glb").instance()
	get_root().add_child(scene)
	var sk = find(scene, "Skeleton")
	var mi = find(scene, "MeshInstance")
	var skin = mi.skin
	var arrays = mi.mesh.surface_get_arrays(0)
	var bind_bone = []
	var poses = []
	for i in range(skin.get_bind_count()):
		var b = skin.get_bind_bone(i)
		if b < 0:
			b = sk.find_bone(skin.get_bind_name(i))
		bind_bone.append(b)
		poses.append(skin.get_bind_pose(i))
	print("bones ", sk.get_bone_count(), " binds ", skin.get_bind_count(), " vertices ", arrays[Mesh.ARRAY_VERTEX].size(), " surfaces ", mi.mesh.get_surface_count())
	var rest = skinned(mi, sk, arrays, bind_bone, poses)
	var lo = rest[0]
	var hi = rest[0]
	for p in rest:
		lo = Vector3(min(lo.x, p.x), min(lo.y, p.y), min(lo.z, p.z))
		hi = Vector3(max(hi.x, p.x), max(hi.y, p.y), max(hi.z, p.z))
	var size = max(hi.x - lo.x, max(hi.y - lo.y, hi.z - lo.z))
	var dead = []
	var tested = 0
	for b in range(sk.get_bone_count()):
		var name = sk.get_bone_name(b)
		if name.ends_with("_end"):
			continue
		tested += 1
		var worst = 0.0
		for axis in [Vector3(1, 0, 0), Vector3(0, 0, 1)]:
			sk.set_bone_pose(b, Transform(Basis(axis, deg2rad(30.0)), Vector3()))
			var now = skinned(mi, sk, arrays, bind_bone, poses)
			for v in range(now.size()):
				worst = max(worst, now[v].distance_to(rest[v]) / size * 100.0)
		sk.set_bone_pose(b, Transform())
		if worst < 0.1:
			dead.append(name)
		print("%-28s max %.2f%%" % [name, worst])
	print("dead bones: ", dead.size(), " of ", tested, " ", dead)
	player = find(scene, "AnimationPlayer")
	if player != null and player.get_animation_list().size() > 0:
		clip = player.get_animation_list()[0]
		var anim = player.get_animation(clip)
		player.play(clip)
		var root = 0
		while sk.get_bone_parent(root) >= 0:
			root = sk.get_bone_parent(root)
		var root_rest = sk.get_bone_global_pose(root).origin
		var travel = 0.0
		var moved = 0.0
		for k in range(9):  # nine instants over the clip, skinned as Godot skins them
			player.seek(anim.length * k / 8.0, true)
			var now = skinned(mi, sk, arrays, bind_bone, poses)
			var shift = sk.get_bone_global_pose(root).origin - root_rest
			moved = max(moved, shift.length() / size * 100.0)
			for v in range(now.size()):  # beside the root's own travel: the limbs' motion
				travel = max(travel, (now[v] - shift).distance_to(rest[v]) / size * 100.0)
		print("clip %s: %.2f s, %d tracks, the root travels %.1f%% of the size, the vertices beside it up to %.1f%%" % [clip, anim.length, anim.get_track_count(), moved, travel])
		player.stop()
		for b in range(sk.get_bone_count()):
			sk.set_bone_pose(b, Transform())
	var args = OS.get_cmdline_args()
	shot = ""
	for a in args:
		if a.ends_with(".png"):
			shot = a
	if shot == "":
		quit()
		return
	# a pose: every bone whose name holds a key turned about its own X axis by that many degrees
	var turns = {"left_lower_arm": 80, "right_upper_arm": -50, "left_lower_leg": -60, "head": 30,
				 "proximal": 50, "intermediate": 50, "distal": 50, "left_hand": 30}
	for b in range(sk.get_bone_count()):
		var n = sk.get_bone_name(b)
		for key in turns:
			if key in n:
				sk.set_bone_pose(b, Transform(Basis(Vector3(1, 0, 0), deg2rad(turns[key])), Vector3()))
	cam = Camera.new()
	get_root().add_child(cam)
	var c = (lo + hi) * 0.5
	cam.look_at_from_position(c + Vector3(0.5 * size, 0.15 * size, 1.1 * size), c, Vector3(0, 1, 0))
	cam.current = true
	var hand_bone = sk.find_bone("left_hand")
	if hand_bone >= 0:  # the hand's place as posed, for the close-up
		var t = sk.global_transform * sk.get_bone_global_pose(hand_bone)
		hand = t.origin
		hand_size = 0.12 * size
	var light = DirectionalLight.new()
	get_root().add_child(light)
	light.look_at_from_position(Vector3(1, 2, 3), Vector3(), Vector3(0, 1, 0))
	frames = 0
	view = cam.transform

var shot = ""
var player = null
var clip = ""
var view = Transform()
var frames = -1
var cam = null
var hand = null
var hand_size = 0.0

func _idle(_delta):
	if frames < 0:
		return false
	frames += 1
	if frames == 4 or frames == 8:
		var img = get_root().get_texture().get_data()
		img.flip_y()
		var path = shot if frames == 4 else shot.replace(".png", "_hand.png")
		img.save_png(path)
		print("saved ", path)
		if frames == 8 or hand == null:
			if clip == "":
				quit()
				return false
			frames = 8
			cam.transform = view
			var sk = find(get_root(), "Skeleton")
			for b in range(sk.get_bone_count()):
				sk.set_bone_pose(b, Transform())
			player.play(clip)
			player.seek(player.get_animation(clip).length / 3.0, true)
			player.stop(false)  # held at that instant
		else:  # outside the left hand (+x), a little in front
			var aim = hand
			cam.look_at_from_position(aim + Vector3(1.1 * hand_size, -0.1 * hand_size, 0.8 * hand_size), aim, Vector3(0, 1, 0))
	if frames == 12:
		var img = get_root().get_texture().get_data()
		img.flip_y()
		var path = shot.replace(".png", "_anim.png")
		img.save_png(path)
		print("saved ", path)
		quit()
	return false
